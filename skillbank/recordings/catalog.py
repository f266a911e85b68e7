"""Which recordings are on disk, the partition key of each, and one catalogue row per file.

Partition keys come from file names but must be safe everywhere Dagster and the lake use
them (paths, UI ranges): ``^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$``. A name that needs
changing gets a short hash of its path appended, so two files never share a key; the
original name stays in the catalogue.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from skillbank.errors import RecordingError
from skillbank.recordings import ros2
from skillbank.recordings.mcap_reader import read_topics

KEY_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
RECORDING_SUFFIXES = (".mcap",)


def partition_key(path: Path) -> str:
    stem = Path(path).stem
    if KEY_PATTERN.match(stem) and ".." not in stem:
        return stem
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).replace("..", "_").lstrip("_.-") or "recording"
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:8]
    return f"{safe[:55]}-{digest}"


@dataclass(frozen=True)
class FoundRecording:
    key: str
    path: Path


def discover(*folders: Path) -> dict[str, Path]:
    """Partition key -> path of every recording under ``folders``, in a stable order."""
    found: dict[str, Path] = {}
    for folder in folders:
        if not Path(folder).is_dir():
            continue
        for path in sorted(Path(folder).rglob("*")):
            if path.suffix in RECORDING_SUFFIXES and path.is_file() and not path.name.startswith("."):
                key = partition_key(path)
                if key in found:  # the same file name in two folders
                    key = f"{key[:55]}-{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
                found[key] = path
    return found


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def describe(key: str, path: Path) -> dict:
    """One catalogue row: what the file is, what it holds, and what is known of it."""
    from skillbank.recordings.mcap_io import GROUND_TRUTH

    path = Path(path)
    row = {
        "recording_id": key,
        "file_name": path.name,
        "path": str(path),
        "sha256": sha256_of(path),
        "size_bytes": path.stat().st_size,
        "truncated": False,
        "error": "",
    }
    try:
        raw = read_topics(path, lambda topic: False)  # summary and metadata only
        counts, start, end = raw.all_topics, raw.start_ns, raw.end_ns
        truth = {k: json.loads(v) for k, v in raw.metadata.get(GROUND_TRUTH, {}).items()}
        if raw.truncated:
            row["truncated"], row["error"] = True, f"damaged, salvaged whole chunks ({raw.problem})"
    except RecordingError as exc:
        counts, start, end, truth = {}, 0, 0, {}
        row["truncated"], row["error"] = True, f"no readable messages ({exc.problem})"
    topics = sorted(counts)
    skills = truth.get("skills", [])
    row.update(
        {
            "start_time": datetime.fromtimestamp(start / 1e9, tz=timezone.utc) if start else None,
            "duration_s": (end - start) / 1e9 if end > start else 0.0,
            "topics": topics,
            "message_counts": [counts[t] for t in topics],
            "n_messages": int(sum(counts.values())),
            "has_pose": ros2.match_topic(topics, ros2.CURRENT_POSE) is not None,
            "plan": truth.get("plan", ""),
            "demonstrator": truth.get("demonstrator", ""),
            "role": truth.get("role", ""),
            "kind": truth.get("kind", ""),
            "label": truth.get("label", ""),
            "skill_sequence": [s["skill"] for s in skills],
            "joint_limit_violations": int(truth.get("joint_limit_violations", 0)),
        }
    )
    return row


CATALOGUE_COLUMNS = {
    "recording_id": "partition key of the recording (from its file name)",
    "file_name": "original file name",
    "path": "absolute path of the file",
    "sha256": "SHA-256 of the file's bytes",
    "size_bytes": "file size, bytes",
    "truncated": "true when the file has no readable summary (cut short, recorder killed)",
    "error": "what could not be read, empty when all is well",
    "start_time": "stamp of the first message, UTC",
    "duration_s": "last minus first message stamp, s",
    "topics": "topics in the file",
    "message_counts": "messages per topic, same order as topics",
    "n_messages": "messages in all",
    "has_pose": "the TCP pose topic (current_pose) is present",
    "plan": "session plan that simulated it (empty for a real bag)",
    "demonstrator": "who demonstrated (ground truth of simulated sessions)",
    "role": "library (template skills) or demo",
    "kind": "skill (one skill) or task (a sequence of skills)",
    "label": "skill name, or task name",
    "skill_sequence": "the skills in order (one for a single-skill demonstration)",
    "joint_limit_violations": "samples with a joint beyond the URDF limits",
}
