"""Decision files on disk: the ``annotations/`` folders of a home, and their intake.

Files: a review tool writes ``annotations/inbox/<recording>.<time>.json`` atomically; the
annotation sensor moves a valid one to ``annotations/decisions/<recording>/<sha>.json``
(kept for ever: the history of every decision) and a refused one to
``annotations/rejected/`` with ``<name>.reason.txt`` beside it.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from skillbank.io import atomic_write_bytes
from skillbank.names import as_text
from skillbank.review.decisions import Decision, DecisionError, parse_decision, sha_of
from skillbank.review.tables import check_decision

if TYPE_CHECKING:
    from upath import UPath


class AnnotationFolders:
    """``annotations/`` of a home: inbox (waiting), decisions (kept), rejected (with reasons)."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.inbox, self.decisions, self.rejected = self.root / "inbox", self.root / "decisions", self.root / "rejected"

    def submit(self, decision: Decision) -> Path:
        """Write a decision into the inbox atomically (the sensor picks it up)."""
        stamp = decision.decided_at.astimezone(UTC).strftime("%Y%m%dT%H%M%S%fZ")
        data = decision.model_dump_json(indent=1).encode()
        return atomic_write_bytes(self.inbox / f"{decision.recording_id}.{stamp}.json", data)

    def waiting(self) -> list[Path]:
        """Inbox files, oldest first (temporary files of writes in progress left out)."""
        dated = []
        for p in self.inbox.glob("*.json"):
            try:
                if p.is_file() and not p.name.startswith("."):
                    dated.append((p.stat().st_mtime, p.name, p))
            except OSError:  # taken away while listed
                continue
        return [p for _, _, p in sorted(dated)]

    def keep(self, path: Path, decision: Decision, sha: str, resolved: list[dict], predicted: list[str]) -> Path:
        """Move a valid inbox file to decisions/<recording>/<sha>.decision.json, its resolved
        segments (and what the proposal predicted) written beside it first."""
        target = self.decisions / decision.recording_id / f"{sha[:16]}.decision.json"
        record = {"sha256": sha, "segments": resolved, "predicted": predicted}
        atomic_write_bytes(target.with_name(f"{sha[:16]}.resolved.json"), json.dumps(record, indent=1).encode())
        path.replace(target)
        return target

    def reject(self, path: Path, reason: str) -> Path:
        """Move a refused inbox file aside with a readable reason beside it; never delete it."""
        self.rejected.mkdir(parents=True, exist_ok=True)
        target = self.rejected / path.name
        n = 1
        while target.exists():
            target, n = self.rejected / f"{path.stem}.{n}{path.suffix}", n + 1
        path.replace(target)
        note = f"{as_text(path.name)} was refused at {datetime.now(UTC).isoformat()}:\n{reason}\n"
        atomic_write_bytes(target.with_name(target.name + ".reason.txt"), note.encode())
        return target

    def kept(self) -> list[Path]:
        """Every kept decision file of every recording."""
        return sorted(self.decisions.glob("*/*.decision.json"))

    def decisions_of(self, recording_id: str) -> list[tuple[Path, Decision]]:
        """Every kept decision of a recording, oldest first (by decided_at, then name)."""
        found = [
            (p, parse_decision(p.read_bytes(), str(p))) for p in (self.decisions / recording_id).glob("*.decision.json")
        ]
        return sorted(found, key=lambda pd: (pd[1].decided_at, pd[0].name))

    def latest(self, recording_id: str) -> tuple[Decision, dict] | None:
        """The newest kept decision of a recording and its resolved record, or None."""
        found = self.decisions_of(recording_id)
        if not found:
            return None
        path, decision = found[-1]
        return decision, json.loads(path.with_name(path.name.replace(".decision.json", ".resolved.json")).read_text())


def intake(folders: AnnotationFolders, lake: UPath) -> tuple[list[Path], dict[str, str]]:
    """Check every inbox file, oldest first, against the lake: a valid one is kept (with its
    resolved segments), a refused one moved to rejected/ with its reason. Returns the kept
    paths and {file name: reason} of the refused."""
    kept, refused = [], {}
    for path in folders.waiting():
        name = as_text(path.name)
        try:
            data = path.read_bytes()
            decision = parse_decision(data, name)
            resolved, predicted = check_decision(decision, lake)
            kept.append(folders.keep(path, decision, sha_of(data), resolved, predicted))
        except FileNotFoundError:  # taken by another intake (the sensor and `skillbank run` at once)
            continue
        except Exception as exc:  # one file fails only itself: a DecisionError, or whatever else it does to the checks
            refused[name] = (
                str(exc)
                if isinstance(exc, DecisionError)
                else f"{name}: could not be checked ({type(exc).__name__}: {exc})"
            )
            try:
                folders.reject(path, refused[name])
            except OSError as moved:  # cannot be moved: left in the inbox, said, and the others go on
                refused[name] += f"; could not be moved to {folders.rejected} ({moved})"
    return kept, refused
