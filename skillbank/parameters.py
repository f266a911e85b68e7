"""Each setting written once: its default, unit and description live on its field of the
domain dataclass (``setting``); the Dagster run config (``assets/params.py``) and the docs'
parameter tables (``parameter_table``) are made from those fields, so they cannot differ."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass


def setting(default, description: str, unit: str = ""):
    """A dataclass field with what it means and its unit (SI; "" for counts, names, flags)."""
    return dataclasses.field(default=default, metadata={"description": description, "unit": unit})


@dataclass(frozen=True)
class Parameter:
    name: str
    type: typing.Any  # the resolved annotation (float, int | None, tuple[float, ...], ...)
    default: typing.Any
    unit: str
    description: str


def parameters(cls, exclude: typing.Iterable[str] = ()) -> list[Parameter]:
    """The settings of a domain dataclass, in field order; every field must say what it is."""
    hints, skipped = typing.get_type_hints(cls), set(exclude)
    unknown = skipped - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ValueError(f"{cls.__name__} has no field {sorted(unknown)}")
    out = []
    for f in dataclasses.fields(cls):
        if f.name in skipped:
            continue
        if "description" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} has no description: declare it with skillbank.parameters.setting")
        out.append(Parameter(f.name, hints[f.name], f.default, f.metadata["unit"], f.metadata["description"]))
    return out


def _shown(value) -> str:
    if value is None:
        return "none"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):
        return ", ".join(_shown(v) for v in value) or "()"
    return f"{value:g}" if isinstance(value, float) else str(value)


def parameter_table(cls, exclude: typing.Iterable[str] = ()) -> str:
    """The settings of a domain dataclass as a Markdown table (name, default, unit, meaning)."""
    lines = ["| parameter | default | unit | meaning |", "|---|---|---|---|"]
    for p in parameters(cls, exclude):
        meaning = p.description.replace("|", "\\|")
        lines.append(f"| `{p.name}` | `{_shown(p.default)}` | {p.unit or '-'} | {meaning} |")
    return "\n".join(lines)
