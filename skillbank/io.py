"""Writing files so a reader sees the old file or the new one, never half of one; a file's
SHA-256; and the two ways into the lake, which may be a local folder or an object store
(``SKILLBANK_LAKE``)."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from upath import UPath  # imported where used: fsspec costs 0.1 s per process, and most need none of it

_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write_bytes(path: Path, data: bytes, exclusive: bool = False) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.
    ``exclusive``: never replace a file; FileExistsError when ``path`` exists, also when
    another writer publishes it at the same moment (a hard link is atomic and never replaces)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; the lake is for analysts to read
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if exclusive:
            os.link(tmp, path)
            os.unlink(tmp)
        else:
            os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def is_local(path: UPath) -> bool:
    return getattr(path, "protocol", "") in ("", "file", "local")


def write_lake_bytes(path: UPath | Path | str, data: bytes) -> UPath:
    """Write a file of the lake (a table, a figure): atomically on a local filesystem; as one
    whole-object put in an object store, which readers never see half-written either."""
    from upath import UPath

    path = UPath(path)
    if is_local(path):
        return UPath(atomic_write_bytes(Path(path.path), data))
    path.write_bytes(data)
    return path


def read_table(path: UPath | Path | str, columns: list[str] | None = None):
    """A lake table: one ``.parquet`` file, or a folder of them (every partition of an asset)."""
    import pandas as pd
    from upath import UPath

    path = UPath(path)
    if is_local(path):
        return pd.read_parquet(Path(path.path), columns=columns)
    return pd.read_parquet(path.path, filesystem=path.fs, columns=columns)  # pyarrow cannot take a UPath itself
