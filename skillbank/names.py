"""Names from the outside: the one rule for skill names, wherever a name enters (import,
decisions, the library), the one rule for recording ids (partition keys), and how any name
from a file is shown as text.

A skill name is a lower-case identifier: a letter, then letters, digits or ``_``, at most 64
characters in all (``line_px``, ``wipe_table``). It names files, Dagster metadata, columns
of reports and options of the review page, so nothing else is let in: no markup, no
spaces, no path separators, no upper case that would make ``Wipe`` and ``wipe`` two skills.
"""

from __future__ import annotations

import re

SKILL_NAME = re.compile(r"[a-z][a-z0-9_]{0,63}")
SKILL_NAME_RULE = "a letter, then lower-case letters, digits or _, at most 64 characters (e.g. wipe_table)"
# A recording id (the partition key the registry gives a recording file): it names files and
# Dagster partitions, so wherever an id comes in, it must match this and hold no "..".
KEY_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def skill_name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a skill name, or None when it can. The name is quoted as text
    (``repr``), so markup or control characters in it are shown, never interpreted."""
    if not isinstance(name, str):
        return f"a skill name is text, not {type(name).__name__}"
    if SKILL_NAME.fullmatch(name):
        return None
    shown = repr(name if len(name) <= 80 else name[:77] + "...")
    return f"{shown} is not a skill name ({SKILL_NAME_RULE})"


def as_text(name: str) -> str:
    """A file name as printable text: bytes that are not UTF-8 (a Latin-1 name from a Windows
    share, which Python keeps as surrogate escapes) shown as ``\\xfc``, so the name can go into
    Parquet, JSON and logs, which take only real text."""
    try:
        return name.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:  # a lone surrogate that is no escaped byte (from JSON, say)
        return name.encode("utf-8", "backslashreplace").decode("utf-8")


def shown(text: str, limit: int = 64) -> str:
    """A value as it may be printed: as it is when plain and short, else quoted (repr) and
    cut, so control characters, escapes and surrogates are shown, never acted on."""
    if text.isprintable() and len(text) <= limit:
        return text
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")
