"""The eleven skills of the thesis as parametric paths, and tasks as chains of them; and
one motion outside them (``EXTRA_SKILLS``: a figure eight) to try teaching a new skill.

A skill is a list of strokes. A stroke is a polyline (k, 3) in metres, relative to the
skill's start, that a hand draws in one movement: a person slows to a stop at the end of
a stroke (the corners of Z and the zigzags) but not inside one (circles, the S).
Shapes lie on a table in the base frame ``fr3_link0``: x points away from the robot, y to
its left, z up; "up" in a drawing is +x. ``size`` is the skill's characteristic length
in metres (a line's length, a circle's diameter, ...), so a plan can scale it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_ARC_POINTS = 240


def _line(*corners) -> list[np.ndarray]:
    """One straight stroke between each consecutive pair of corners."""
    pts = [np.asarray(c, dtype=float) for c in corners]
    return [np.linspace(a, b, 2) for a, b in zip(pts[:-1], pts[1:])]


def _arc(centre, radius: float, start: float, stop: float) -> np.ndarray:
    """Points of a horizontal arc from angle ``start`` to ``stop`` (rad, CCW positive)."""
    theta = np.linspace(start, stop, _ARC_POINTS)
    c = np.asarray(centre, dtype=float)
    return np.column_stack([c[0] + radius * np.cos(theta), c[1] + radius * np.sin(theta), np.full_like(theta, c[2])])


def _relative(strokes: list[np.ndarray]) -> list[np.ndarray]:
    origin = strokes[0][0].copy()
    return [s - origin for s in strokes]


def line_py(size: float) -> list[np.ndarray]:
    return _line((0, 0, 0), (0, size, 0))


def line_ny(size: float) -> list[np.ndarray]:
    return _line((0, 0, 0), (0, -size, 0))


def line_px(size: float) -> list[np.ndarray]:
    return _line((0, 0, 0), (size, 0, 0))


def diagonal_pxpy(size: float) -> list[np.ndarray]:
    side = size / np.sqrt(2.0)
    return _line((0, 0, 0), (side, side, 0))


def circle_ccw(size: float) -> list[np.ndarray]:
    r = size / 2
    return _relative([_arc((r, 0, 0), r, np.pi, 3 * np.pi)])


def circle_cw(size: float) -> list[np.ndarray]:
    r = size / 2
    return _relative([_arc((r, 0, 0), r, np.pi, -np.pi)])


def semicircle_ccw(size: float) -> list[np.ndarray]:
    r = size / 2
    return _relative([_arc((r, 0, 0), r, np.pi, 2 * np.pi)])


def s_shape(size: float) -> list[np.ndarray]:
    # Two half circles of opposite turn, one flowing stroke, tangent continuous.
    r = size / 4
    upper = _arc((0, r, 0), r, -np.pi / 2, np.pi / 2)
    lower = _arc((0, 3 * r, 0), r, -np.pi / 2, -3 * np.pi / 2)
    return _relative([np.vstack([upper, lower[1:]])])


def z_mirrored(size: float) -> list[np.ndarray]:
    # top-right -> top-left -> bottom-right -> bottom-left, a stop at each corner
    return _line((0, 0, 0), (0, size, 0), (-size, 0, 0), (-size, size, 0))


def updown_y(size: float) -> list[np.ndarray]:
    # up-down-up-down on the table, advancing along +y
    a, d = size / 2, size / 4
    return _line((0, 0, 0), (a, d, 0), (0, 2 * d, 0), (a, 3 * d, 0), (0, 4 * d, 0))


def updown_z(size: float) -> list[np.ndarray]:
    # up-down-up-down in the vertical plane, advancing along +y
    a, d = size / 2, size / 4
    return _line((0, 0, 0), (0, d, a), (0, 2 * d, 0), (0, 3 * d, a), (0, 4 * d, 0))


def figure_eight(size: float) -> list[np.ndarray]:
    # one flowing stroke: a counter-clockwise loop, then a clockwise one, an 8 along y
    r = size / 4
    first = _arc((0, r, 0), r, -np.pi / 2, 3 * np.pi / 2)
    second = _arc((0, -r, 0), r, np.pi / 2, -3 * np.pi / 2)
    return _relative([np.vstack([first, second[1:]])])


@dataclass(frozen=True)
class Skill:
    name: str
    description: str
    default_size: float  # m
    strokes: Callable[[float], list[np.ndarray]]


SKILLS: dict[str, Skill] = {
    s.name: s
    for s in [
        Skill("line_py", "straight line towards +y", 0.30, line_py),
        Skill("line_ny", "straight line towards -y", 0.30, line_ny),
        Skill("line_px", "straight line towards +x", 0.25, line_px),
        Skill("diagonal_pxpy", "diagonal line towards +x+y", 0.30, diagonal_pxpy),
        Skill("circle_ccw", "counter-clockwise circle (seen from above)", 0.18, circle_ccw),
        Skill("circle_cw", "clockwise circle (seen from above)", 0.18, circle_cw),
        Skill("semicircle_ccw", "counter-clockwise half circle", 0.22, semicircle_ccw),
        Skill("s_shape", "S: two half circles turning opposite ways", 0.24, s_shape),
        Skill("z_mirrored", "mirrored Z, stopping at its corners", 0.20, z_mirrored),
        Skill("updown_y", "up-down-up-down on the table, advancing along y", 0.20, updown_y),
        Skill("updown_z", "up-down-up-down in the vertical plane, advancing along y", 0.20, updown_z),
    ]
}


# not in the thesis' library: plans name it where a new motion should appear ("all" is the eleven)
EXTRA_SKILLS: dict[str, Skill] = {
    "figure_eight": Skill("figure_eight", "a figure eight along y, one flowing stroke", 0.24, figure_eight)
}
KNOWN_SKILLS: dict[str, Skill] = {**SKILLS, **EXTRA_SKILLS}


def skill_strokes(name: str, size: float | None = None) -> list[np.ndarray]:
    """Strokes of skill ``name`` at ``size`` metres (its default when None)."""
    skill = KNOWN_SKILLS[name]
    return skill.strokes(skill.default_size if size is None else size)


def nominal_path(name: str, size: float | None = None) -> np.ndarray:
    """The whole nominal path of a skill as one polyline (k, 3), relative to its start."""
    return np.vstack(skill_strokes(name, size))


def stroke_length(stroke: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(stroke, axis=0), axis=1).sum())


def point_along(stroke: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """Points at ``fraction`` (0..1) of a stroke's arc length, shape (len(fraction), 3)."""
    seg = np.linalg.norm(np.diff(stroke, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    s /= s[-1]
    return np.column_stack([np.interp(fraction, s, stroke[:, i]) for i in range(3)])


def distance_to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance (m) from each of ``points`` (n, 3) to the polyline ``path`` (k, 3)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(axis=1), 1e-18)
    best = np.full(len(points), np.inf)
    for start in range(0, len(points), 2048):  # bounded memory for long recordings
        p = points[start : start + 2048, None, :]
        u = np.clip(((p - a) * ab).sum(axis=2) / denom, 0.0, 1.0)
        closest = a + u[..., None] * ab
        best[start : start + 2048] = np.sqrt(((p - closest) ** 2).sum(axis=2)).min(axis=1)
    return best
