"""Flagged segments that look alike take turns in the queue: one question per new motion,
its most typical demonstration first, grouped where the library says two skills are apart."""

import numpy as np

from skillbank.learning.library import unit_size
from skillbank.learning.template_distance import TemplateDistance, distances, shapes
from skillbank.review.alike import alike, apart, segment_shapes, turns
from skillbank.review.queue import usefulness

N = 300


def _demo(kind: str, rng, wobble: float, warp: float) -> np.ndarray:
    """One person's drawing of a planar shape (N, 3): a smooth wobble of ``wobble`` (size
    1) and a speed that varies by up to ``warp``, at a size and place of its own."""
    u = np.linspace(0, 1, N)
    speed = 1 + warp * np.sin(2 * np.pi * (u + rng.random()))
    u = np.cumsum(speed) / np.sum(speed)
    path = {
        "circle": np.column_stack([np.cos(2 * np.pi * u), np.sin(2 * np.pi * u), 0 * u]),
        "circle_cw": np.column_stack([np.cos(2 * np.pi * u), -np.sin(2 * np.pi * u), 0 * u]),
        "line": np.column_stack([u, 0 * u, 0 * u]),
        "line_y": np.column_stack([0 * u, u, 0 * u]),
        "updown": np.column_stack([0 * u, 0 * u, np.abs(np.sin(3 * np.pi * u))]),
        "s": np.column_stack([np.sin(2 * np.pi * u), u, 0 * u]),
        "eight": np.column_stack([np.sin(2 * np.pi * u), np.sin(4 * np.pi * u), 0 * u]),
        "zigzag": np.column_stack([u, np.abs(((4 * u) % 2) - 1), 0 * u]),
    }[kind]
    knots = rng.normal(0, wobble, (5, 3))
    drift = np.column_stack([np.interp(u, np.linspace(0, 1, 5), knots[:, i]) for i in range(3)])
    return rng.uniform(0.05, 0.2) * (path + drift) + rng.normal(0, 0.3, 3)


def _apart(rng) -> float:
    """Where two skills are apart (``alike.apart``) by a library of six skills, two templates
    each, some as near each other as a lab's (a circle either way, a line along x or y)."""
    kinds = ("circle", "circle_cw", "line", "line_y", "updown", "s")
    demos = [_demo(k, rng, 0.03, 0.1) for k in kinds for _ in (0, 1)]
    series = [unit_size(d - d.mean(axis=0)) for d in demos]
    ids = [f"{k}-{i}" for k in kinds for i in (0, 1)]
    detector = TemplateDistance().fit(np.stack(series), [i.split("-")[0] for i in ids], ids)
    return apart({"calibration": detector.calibration_, "threshold": detector.threshold_})


def test_new_motions_shown_by_several_people_group_by_motion():
    rng = np.random.default_rng(7)
    threshold = _apart(rng)
    shown = ["eight"] * 5 + ["zigzag"] * 3 + ["circle"]  # two new motions by several people, one odd known one
    demos = [_demo(k, rng, 0.08, 0.3) for k in shown]
    # each as a segment of a longer recording, cut out the way the queue cuts them
    series = np.concatenate(demos)
    bounds = np.cumsum([0] + [len(d) for d in demos])
    said = alike(segment_shapes(series, list(zip(bounds[:-1], bounds[1:])), 300, "centre"), threshold, range(9))

    groups = [s["group"] for s in said]
    assert len(set(groups[:5])) == 1 and len(set(groups[5:8])) == 1  # one group per motion
    assert len({groups[0], groups[5], groups[8]}) == 3  # and motions apart
    assert [s["size"] for s in said] == [5] * 5 + [3] * 3 + [1]
    assert sorted(s["turn"] for s in said[:5]) == [0, 1, 2, 3, 4] and said[8]["turn"] == 0


def test_the_most_typical_demonstration_is_asked_first():
    rng = np.random.default_rng(3)
    demos = [_demo("eight", rng, 0.03, 0.1) for _ in range(4)] + [_demo("eight", rng, 0.25, 0.5)]  # one odd drawing
    shaped = shapes(np.stack([unit_size(d - d.mean(axis=0)) for d in demos]))
    d = distances(shaped, shaped)
    d = (d + d.T) / 2
    np.fill_diagonal(d, 0)
    turn, size = turns(d, np.zeros(5, dtype=int), range(5))
    assert turn[np.argmin(d.sum(axis=1))] == 0 and turn[4] == 4  # the medoid first, the odd one last
    assert list(size) == [5] * 5
    # a task with three segments of the motion is one demonstration of it: the other recording is second
    owners = ["task"] * 3 + ["other"] * 2
    turn, size = turns(d, np.zeros(5, dtype=int), owners)
    assert list(size) == [2] * 5 and sorted(set(turn)) == [0, 1]
    assert len({t for t, o in zip(turn, owners) if o == "task"}) == 1  # one turn per recording


def test_the_queue_asks_each_new_motion_once_before_any_twice():
    def row(rid, turn, size, margin=0.1):
        return {
            "recording_id": rid,
            "status": "waiting",
            "flagged_new": 1,
            "margin": margin,
            "recorded": rid,
            "alike": {"segment": 0, "group": 0, "turn": turn, "size": size},
        }

    rows = [row("a", 1, 4), row("b", 0, 4), row("c", 0, 2), row("d", 2, 4), row("e", 1, 2)]
    rows.append({**row("f", 0, 0), "flagged_new": 0, "alike": None, "margin": 0.01})  # unsure, not flagged
    assert [r["recording_id"] for r in sorted(rows, key=usefulness)] == ["b", "c", "a", "e", "d", "f"]
