"""The registry of recordings: which files are registered, under which partition key.

A key, once given, stays with its file (``registry.json`` in the home, relative paths),
so a later file with the same name never takes over an existing partition. Keys come
from file names but must be safe everywhere Dagster and the lake use them (paths, UI
ranges): ``^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$``; a name that is not safe, or already
taken, gets a short hash of its relative path appended. New files are checked before
they are registered: one that cannot be a recording (not MCAP, no pose topic) is moved
to ``quarantine/`` with a reason file beside it, never deleted.

The registry also keeps each file's size, modification time and SHA-256, so a changed
file is noticed (and hashed) without reading every file on every sensor tick.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from skillbank.errors import RecordingError
from skillbank.home import Home
from skillbank.io import atomic_write_bytes, sha256_of
from skillbank.names import KEY_PATTERN, as_text

RECORDING_SUFFIXES = (".mcap", ".parquet")
UNSETTLED = "still being written"  # a file that changed while it was looked at
ROSBAG2_METADATA = "metadata.yaml"  # beside the .mcap of a rosbag2 bag folder: part of the bag, left in place


def safe_key(stem: str, relpath: str, taken: set[str]) -> str:
    if KEY_PATTERN.match(stem) and ".." not in stem and stem not in taken:
        return stem
    clean = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).replace("..", "_").strip("_.-") or "recording"
    return f"{clean[:55]}-{hashlib.sha1(os.fsencode(relpath)).hexdigest()[:8]}"  # fsencode: names need not be UTF-8


def _unique_key(stem: str, relpath: str, taken: set[str]) -> str:
    """``safe_key``, made again until it is not ``taken`` (a hashed key can collide too)."""
    key = safe_key(stem, relpath, taken)
    while key in taken:
        key = safe_key(f"{key}_", relpath + key, taken)
    return key


def recording_problem(path: Path) -> str | None:
    """Why ``path`` cannot be registered as a recording, or None when it can."""
    from skillbank.recordings import ros2
    from skillbank.recordings.bag import type_problem
    from skillbank.recordings.container_reader import read_topics

    if path.suffix not in RECORDING_SUFFIXES:
        return (
            f"not a recording (only {' and '.join(RECORDING_SUFFIXES)} files are taken in; "
            "tabular demonstrations (CSV, Parquet) go through `skillbank import`)"
        )
    if path.stat().st_size == 0:
        return "empty file (0 bytes)"
    if path.suffix == ".parquet":
        from skillbank.recordings.tabular import check_tabular_recording

        return check_tabular_recording(path)
    try:
        raw = read_topics(path, lambda topic: False)
    except RecordingError as exc:
        return exc.problem
    except OSError as exc:
        return f"cannot be read ({exc})"
    pose = ros2.match_topic(list(raw.all_topics), ros2.CURRENT_POSE)
    if pose is None:
        return f"required topic {ros2.CURRENT_POSE} is missing (topics: {', '.join(sorted(raw.all_topics)) or 'none'})"
    if raw.all_topics.get(pose, 0) == 0 and not raw.truncated:
        return f"required topic {pose} has no messages"
    if raw.types.get(pose, "") != ros2.TOPIC_TYPES[ros2.CURRENT_POSE]:
        return type_problem(pose, raw.types.get(pose) or "(no schema)", ros2.CURRENT_POSE)
    return None


def _inside_home(rel: str) -> bool:
    parts = Path(rel).parts
    return not Path(rel).is_absolute() and ".." not in parts and len(parts) > 1 and parts[0] in ("raw", "inbox")


@dataclass
class Registration:
    added: list[str] = field(default_factory=list)  # new partition keys
    changed: dict[str, str] = field(default_factory=dict)  # key -> new sha256 of a re-written file
    quarantined: dict[str, str] = field(default_factory=dict)  # original relative path -> reason
    unsettled: list[str] = field(default_factory=list)  # still being written: looked at next time
    waiting: list[str] = field(default_factory=list)  # over this look's max_bytes: looked at next time


class Registry:
    """``settle_s``: a file modified more recently than this is left for the next look (it
    may still be being copied in); 0 takes every file as it is."""

    def __init__(self, home: Home, settle_s: float = 0.0):
        self.home = home
        self.path = home.root / "registry.json"
        self.settle_s = settle_s

    def load(self) -> dict[str, dict]:
        """{relative path: {key, sha256, size, mtime_ns}} of every registered file."""
        try:
            return json.loads(self.path.read_text())
        except FileNotFoundError:
            return {}

    def recordings(self) -> dict[str, Path]:
        """Partition key -> file, for every registered recording. An entry that points
        outside raw/ or inbox/ (a hand-edited registry.json) is not followed."""
        return {
            entry["key"]: self.home.root / rel
            for rel, entry in self.load().items()
            if _inside_home(rel) and KEY_PATTERN.match(entry["key"])
        }

    def files(self) -> list[Path]:
        """Recording files under raw/ and every file dropped into the inbox (one that is no
        recording is quarantined there, so it is not silently ignored). Hidden files are
        copies still in progress (rsync, editors) and are left alone."""
        out = []
        for folder, everything in ((self.home.raw, False), (self.home.inbox, True)):
            if folder.is_dir():
                out += [
                    p
                    for p in folder.rglob("*")
                    if p.is_file()
                    and not p.name.startswith(".")
                    and (p.suffix in RECORDING_SUFFIXES or (everything and p.name != ROSBAG2_METADATA))
                ]
        return sorted(out)

    def update(self, max_bytes: float = float("inf")) -> Registration:
        """Register new files, notice changed ones, quarantine the ones that cannot be
        recordings. Deterministic: new files are taken in sorted path order.
        ``max_bytes``: read (check and hash) at most this much of new or changed files, at
        least one file; the later ones are left ``waiting`` for the next look, so a sensor
        tick stays short however many files were dropped in at once. Whatever one file is or
        does, it fails only itself: the others are registered all the same."""
        entries = self.load()
        taken = {e["key"] for e in entries.values()}
        by_sha = {e["sha256"]: rel for rel, e in entries.items()}
        result, dirty, spent = Registration(), False, 0
        now = time.time()
        for path in self.files():
            rel = path.relative_to(self.home.root).as_posix()
            try:
                stat = path.stat()
            except OSError:  # gone since it was listed (moved away, renamed by the copier)
                continue
            if now - stat.st_mtime < self.settle_s:
                result.unsettled.append(rel)
                continue
            entry = entries.get(rel)
            if entry and entry["size"] == stat.st_size and entry["mtime_ns"] == stat.st_mtime_ns:
                continue
            if result.waiting or (spent and spent + stat.st_size > max_bytes):  # over budget: the rest waits, in order
                result.waiting.append(rel)
                continue
            spent += stat.st_size
            problem, sha = self._look_safely(path, stat)
            if problem == UNSETTLED:
                result.unsettled.append(rel)
                continue
            if problem is not None and entry is None:  # a registered file that went bad keeps its partition
                self._set_aside(path, problem, result)
                continue
            if sha is None:  # a registered file that can no longer be read: looked at again next time
                continue
            if entry is None and sha in by_sha:  # the same recording twice would count twice in training
                self._set_aside(
                    path, f"same content as {by_sha[sha]} (recording {entries[by_sha[sha]]['key']})", result
                )
                continue
            dirty = True
            if entry is None:
                by_sha[sha] = rel
                key = _unique_key(path.stem, rel, taken)
                taken.add(key)
                entries[rel] = {"key": key, "sha256": sha, "size": stat.st_size, "mtime_ns": stat.st_mtime_ns}
                result.added.append(key)
            else:
                if sha != entry["sha256"]:
                    result.changed[entry["key"]] = sha
                entry.update(sha256=sha, size=stat.st_size, mtime_ns=stat.st_mtime_ns)
        if dirty:
            atomic_write_bytes(self.path, json.dumps(entries, indent=1, sort_keys=True).encode())
        return result

    def _look_safely(self, path: Path, stat: os.stat_result) -> tuple[str | None, str | None]:
        """``_look``, where a file that breaks the checks themselves is bad input (its
        problem), not a bug to stop for."""
        try:
            return self._look(path, stat)
        except Exception as exc:
            return f"could not be checked ({type(exc).__name__}: {exc})", None

    def _look(self, path: Path, stat: os.stat_result) -> tuple[str | None, str | None]:
        """(why the file cannot be a recording or None, its SHA-256). UNSETTLED when the
        file changed while it was read: the size, time and hash kept are of the same bytes."""
        problem = recording_problem(path)
        sha = sha256_of(path)
        after = path.stat()
        if (after.st_size, after.st_mtime_ns) != (stat.st_size, stat.st_mtime_ns):
            return UNSETTLED, None
        return problem, sha

    def _set_aside(self, path: Path, reason: str, result: Registration) -> None:
        rel, reason = path.relative_to(self.home.root).as_posix(), as_text(reason)
        try:
            self.quarantine(path, reason)
        except OSError as exc:  # cannot be moved (permissions): left in place, said, and the rest goes on
            reason = f"{reason}; could not be moved to quarantine ({exc})"
        result.quarantined[as_text(rel)] = reason

    def quarantine(self, path: Path, reason: str) -> Path:
        """Move a bad input aside, with a reason file next to it; never delete it."""
        rel = path.relative_to(self.home.root)
        target = self.home.quarantine / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if target.exists():
            target = target.with_name(f"{target.stem}.{datetime.now(UTC):%Y%m%dT%H%M%S%f}{target.suffix}")
        shutil.move(str(path), target)
        note = {"file": as_text(str(rel)), "reason": reason, "quarantined_at": datetime.now(UTC).isoformat()}
        atomic_write_bytes(target.with_name(target.name + ".reason.json"), json.dumps(note, indent=1).encode())
        return target
