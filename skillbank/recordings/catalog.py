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

from skillbank.recordings import ros2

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


def _scan_damaged(path: Path) -> tuple[dict[str, int], int, int]:
    """Message counts and time span recovered chunk by chunk from a file without summary."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    topics, counts, first, last = {}, {}, None, None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = topics.get(record.channel_id, str(record.channel_id))
                    counts[topic] = counts.get(topic, 0) + 1
                    first = record.log_time if first is None else min(first, record.log_time)
                    last = record.log_time if last is None else max(last, record.log_time)
        except Exception:  # the damaged tail: keep what the whole chunks before it held
            pass
    return counts, first or 0, last or 0


def describe(key: str, path: Path) -> dict:
    """One catalogue row: what the file is, what it holds, and what is known of it."""
    from mcap.reader import make_reader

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
    truth, counts, start, end = {}, {}, 0, 0
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise ValueError("no summary")
            stats = summary.statistics
            counts = {c.topic: int(stats.channel_message_counts.get(cid, 0)) for cid, c in summary.channels.items()}
            start, end = stats.message_start_time, stats.message_end_time
            for record in reader.iter_metadata():
                if record.name == GROUND_TRUTH:
                    truth = {k: json.loads(v) for k, v in record.metadata.items()}
    except Exception as exc:  # damaged or not MCAP: count what can be salvaged
        counts, start, end = _scan_damaged(path)
        row["truncated"] = True
        row["error"] = f"summary unreadable ({type(exc).__name__}: {exc})"
        if not counts:
            row["error"] = f"no readable messages ({type(exc).__name__}: {exc})"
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
