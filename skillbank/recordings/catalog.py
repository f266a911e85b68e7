"""One catalogue row per recording file: what it is, what it holds, what is known of it."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

from skillbank.columns import Column, Columns
from skillbank.errors import RecordingError
from skillbank.io import sha256_of
from skillbank.names import as_text
from skillbank.recordings import ros2
from skillbank.recordings.container_reader import read_topics

# what a recording is for (its ground truth's role): a library template, a demonstration to
# recognise, or the robot's execution of a confirmed program (checked against the program,
# never a template nor reviewed: its segments would teach the library the robot's own motion)
EXECUTION_ROLE = "execution"


def describe(key: str, path: Path, sha256: str | None = None, shown_path: str | None = None) -> dict:
    """One catalogue row: what the file is, what it holds, and what is known of it
    (``sha256`` when the caller knows it already, e.g. from the registry; ``shown_path``:
    the path as the catalogue gives it, relative to the home, else ``path`` itself)."""
    from skillbank.recordings.bag import GROUND_TRUTH, parse_ground_truth

    path = Path(path)
    row = {
        "recording_id": key,
        "file_name": as_text(path.name),
        "path": as_text(shown_path if shown_path is not None else str(path)),
        "sha256": sha256 or sha256_of(path),
        "size_bytes": path.stat().st_size,
        "truncated": False,
        "error": "",
    }
    try:
        if path.suffix == ".parquet":
            return {**row, **_describe_tabular(path)}
        raw = read_topics(path, lambda topic: False)  # summary and metadata only
        counts, start, end = raw.all_topics, raw.start_ns, raw.end_ns
        truth = parse_ground_truth(raw.metadata.get(GROUND_TRUTH, {}))
        if raw.truncated:
            row["truncated"], row["error"] = True, f"damaged, salvaged whole chunks ({raw.problem})"
        elif raw.problem:
            row["error"] = raw.problem
    except Exception as exc:  # unreadable: the row says so, the catalogue goes on
        counts, start, end, truth = {}, 0, 0, {}
        problem = exc.problem if isinstance(exc, RecordingError) else f"{type(exc).__name__}: {exc}"
        row["truncated"], row["error"] = True, f"no readable messages ({problem})"
    topics = sorted(counts)
    listed = truth.get("skills")
    skills = listed if isinstance(listed, list) else []

    def text(name: str) -> str:  # a file's metadata may hold any JSON: only text is text
        return as_text(truth[name]) if isinstance(truth.get(name), str) else ""

    row.update(
        {
            "start_time": _utc(start),
            "duration_s": (end - start) / 1e9 if end > start else 0.0,
            "topics": topics,
            "message_counts": [counts[t] for t in topics],
            "n_messages": int(sum(counts.values())),
            "has_pose": ros2.match_topic(topics, ros2.CURRENT_POSE) is not None,
            "plan": text("plan"),
            "split": "heldout" if text("split") == "heldout" else "dev",
            "demonstrator": text("demonstrator"),
            "role": text("role"),
            "kind": text("kind"),
            "label": text("label"),
            "skill_sequence": [as_text(str(s.get("skill", ""))) for s in skills if isinstance(s, dict)],
            "joint_limit_violations": _count(truth.get("joint_limit_violations", 0)),
        }
    )
    return row


def _utc(stamp_ns: int) -> datetime | None:
    try:
        return datetime.fromtimestamp(stamp_ns / 1e9, tz=UTC) if stamp_ns else None
    except (OverflowError, OSError, ValueError):  # a damaged statistics record: no time, not no row
        return None


def _count(value) -> int:
    try:
        return int(value)
    except (TypeError, ValueError, OverflowError):
        return 0


def _describe_tabular(path: Path) -> dict:
    import pyarrow.parquet as pq

    from skillbank.recordings.tabular import tabular_meta

    meta = tabular_meta(path)
    t = pq.read_table(path, columns=["t"]).column("t").to_numpy()
    skill = meta.get("skill", "")
    return {
        "start_time": None,
        "duration_s": float(t[-1] - t[0]) if len(t) else 0.0,
        "topics": [],
        "message_counts": [],
        "n_messages": len(t),
        "has_pose": True,
        "plan": "",
        "split": "dev",
        "demonstrator": "",
        "role": meta.get("role", ""),
        "kind": "skill" if skill else "",
        "label": skill,
        "skill_sequence": [skill] if skill else [],
        "joint_limit_violations": 0,
    }


CATALOGUE_COLUMNS: Columns = {
    "recording_id": "partition key of the recording (from its file name)",
    "file_name": "original file name",
    "path": "the file, relative to the home (SKILLBANK_HOME) when it lies in it",
    "sha256": "SHA-256 of the file's bytes",
    "size_bytes": Column("file size", "bytes"),
    "truncated": "true when the file has no readable summary (cut short, recorder killed)",
    "error": "what could not be read, empty when all is well",
    "start_time": "stamp of the first message (UTC)",
    "duration_s": Column("last minus first message stamp", "s"),
    "topics": "topics in the file",
    "message_counts": "messages per topic, same order as topics",
    "n_messages": "messages in all (rows of an imported table)",
    "has_pose": "the TCP pose topic (current_pose) is present",
    "plan": "session plan that simulated it (empty for a real bag)",
    "split": "dev (parameters may be chosen on it; real recordings too) or heldout (only tested on, never a template)",
    "demonstrator": "who demonstrated (ground truth of simulated sessions)",
    "role": f"library (template skills), demo, or {EXECUTION_ROLE} (the robot running a confirmed program)",
    "kind": "skill (one skill) or task (a sequence of skills)",
    "label": "skill name, or task name",
    "skill_sequence": "the skills in order (one for a single-skill demonstration)",
    "joint_limit_violations": "samples with a joint beyond the URDF limits",
}
