"""Fitted models on disk, in a format that cannot run code when loaded.

A model is ``<models>/<name>/<version>.npz`` (numpy arrays only, loaded with
allow_pickle=False) and ``<version>.json`` (what it is: its parameters, the SHA-256 of the
arrays, and the versions of the libraries that made it), plus ``current.json`` naming the
version in use. Loading refuses a file whose hash does not match (tampered or half
written) and a model made by other library versions, with a message saying so.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
from datetime import UTC, datetime
from importlib.metadata import version as installed
from pathlib import Path

import numpy as np

from skillbank.errors import SkillbankError
from skillbank.io import atomic_write_bytes

FORMAT = "skillbank.model/1"
LIBRARIES = ("numpy", "scikit-learn", "sktime", "scipy", "skillbank")


class ModelError(SkillbankError):
    """A stored model is missing, damaged, or was made by other library versions."""


def library_versions() -> dict[str, str]:
    return {name: installed(name) for name in LIBRARIES}


VERSION = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def _checked(version: str) -> str:
    if not VERSION.match(version) or ".." in version:
        raise ModelError(f"{version!r} is not a model version")
    return version


def save_model(
    folder: Path, name: str, version: str, arrays: dict[str, np.ndarray], params: dict, current: bool = True
) -> Path:
    """Store a model (and make it the current one unless ``current`` is False); returns
    the manifest's path."""
    _checked(version)
    buffer = io.BytesIO()
    np.savez(buffer, allow_pickle=True, **arrays)  # numpy's default, named: no array can take its place
    data = buffer.getvalue()
    where = Path(folder) / name
    atomic_write_bytes(where / f"{version}.npz", data)
    manifest = {
        "format": FORMAT,
        "name": name,
        "version": version,
        "created": datetime.now(UTC).isoformat(),
        "sha256": hashlib.sha256(data).hexdigest(),
        "libraries": library_versions(),
        "params": params,
    }
    path = atomic_write_bytes(where / f"{version}.json", json.dumps(manifest, indent=1, sort_keys=True).encode())
    if current:
        make_current(folder, name, version)
    return path


def make_current(folder: Path, name: str, version: str) -> None:
    atomic_write_bytes(Path(folder) / name / "current.json", json.dumps({"version": _checked(version)}).encode())


def current_version(folder: Path, name: str) -> str:
    pointer = Path(folder) / name / "current.json"
    try:
        version = json.loads(pointer.read_bytes())["version"]
    except FileNotFoundError:
        raise ModelError(f"no {name} model in {Path(folder)}: train one first (`skillbank run`)") from None
    except (ValueError, TypeError, KeyError, IndexError) as exc:  # not JSON, not an object, no version
        raise ModelError(
            f"{pointer}: damaged pointer to the current {name} ({type(exc).__name__}): "
            "re-train (`skillbank run`) or restore the file"
        ) from None
    if not isinstance(version, str):
        raise ModelError(f"{pointer}: damaged pointer to the current {name} (version is not text)")
    return version


def current_or_none(folder: Path, name: str) -> str | None:
    """The current version, or None when there is none yet (or its pointer is damaged)."""
    try:
        return current_version(folder, name)
    except ModelError:
        return None


def read_manifest(folder: Path, name: str, version: str | None = None) -> dict:
    """The manifest of a stored model (the current one by default), to say what the model
    is; its arrays are neither read nor checked (``load_model`` does that before any use)."""
    version = _checked(version or current_version(folder, name))
    path = Path(folder) / name / f"{version}.json"
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise ModelError(f"{name} model {version}: {path} is missing") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: damaged manifest ({type(exc).__name__})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ModelError(f"{path}: not a {FORMAT} manifest")
    return manifest


def load_model(folder: Path, name: str, version: str | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """(arrays, manifest) of a stored model (the current one by default)."""
    version = _checked(version or current_version(folder, name))
    where = Path(folder) / name
    try:
        manifest = json.loads((where / f"{version}.json").read_text())
        data = (where / f"{version}.npz").read_bytes()
    except FileNotFoundError as exc:
        raise ModelError(f"{name} model {version}: {exc.filename} is missing") from None
    if manifest.get("format") != FORMAT:
        raise ModelError(f"{where / version}.json: not a {FORMAT} manifest")
    if hashlib.sha256(data).hexdigest() != manifest["sha256"]:
        raise ModelError(f"{where / version}.npz does not match its manifest's SHA-256: damaged or tampered with")
    made, here = manifest["libraries"], library_versions()
    different = {k: (made.get(k), v) for k, v in here.items() if made.get(k) != v}
    if different:
        listed = ", ".join(f"{k} {a} (here {b})" for k, (a, b) in different.items())
        raise ModelError(
            f"{name} model {version} was made with {listed}: re-train it with these versions (`skillbank run`)"
        )
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except ValueError as exc:  # an object array: numpy refuses to unpickle it
        raise ModelError(f"{where / version}.npz holds something other than plain arrays ({exc})") from None
    return arrays, manifest
