"""Which waiting segments flagged new look alike: one question per new motion first.

When several people showed the same motion the library lacks, every one of their segments
is flagged new, and a queue that only puts flagged segments first asks the same question
again and again (the learning curve's first round did: benchmarks.md, "The learning
curve of the review loop"). The flagged segments are grouped by the novelty detector's own
measure, the DTW distance between their shapes (``skillbank.learning.template_distance``),
with average linkage cut where the library says two skills are apart (``apart``): at the
distance below which almost no two different skills of the library come (the low quantile
of the distances between each skill's templates and the others' that the detector's
threshold is calibrated on). So a group is, on average, closer together than almost any
two skills the library knows. Groups count recordings, not segments (``turns``).

The order it asks in: each group's most typical segment first (its medoid, the least
total distance to the rest of its group: a template of the motion, not of one person's
odd way of drawing it), larger groups first; then the second of each group, and so on.
A group's second answer is a second demonstration of a skill the first named, which is
what the promotion gate asks for when a skill taught once pulls other people's
demonstrations to it.
"""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform

from skillbank.learning.library import pieces_as_library_series
from skillbank.learning.template_distance import distances, shapes


def apart(model: dict) -> float:
    """Where two skills are apart by the library of ``model`` (``queue.model_calibration``
    of a template-distance detector): its calibration's quantile of the distances between
    different skills, or its novelty threshold when it has no two skills to measure."""
    novel = model["calibration"].get("novel_quantile")
    return float(novel) if isinstance(novel, (int, float)) and np.isfinite(novel) else float(model["threshold"])


def segment_shapes(series: np.ndarray, spans, length: int, alignment: str) -> np.ndarray:
    """The shapes (n, LENGTH, channels) of the pieces ``series[a:b]`` of a preprocessed
    demonstration as the template distance compares them: library series of the model's
    ``length`` and ``alignment``, resampled to the distance's LENGTH."""
    return shapes(np.stack(pieces_as_library_series(series, spans, length, alignment)))


def groups(distance: np.ndarray, threshold: float) -> np.ndarray:
    """Group labels 0..k-1 of items with pairwise ``distance`` (n, n): average linkage, a
    group's members no farther apart than ``threshold`` on average."""
    n = len(distance)
    if n < 2:
        return np.zeros(n, dtype=int)
    tree = linkage(squareform(np.asarray(distance, dtype=float), checks=False), method="average")
    return fcluster(tree, t=threshold, criterion="distance") - 1


def turns(distance: np.ndarray, labels: np.ndarray, owners) -> tuple[np.ndarray, np.ndarray]:
    """Per item: its owner's turn within the item's group and the group's size, both in
    owners (recordings: a task with three segments of one motion is one demonstration of
    it, not three). The owner whose item is the group's most typical (least total distance
    to the group) goes first, then by their own most typical item; ties by position."""
    distance, labels, owners = np.asarray(distance, dtype=float), np.asarray(labels), np.asarray(owners)
    turn, size = np.zeros(len(labels), dtype=int), np.zeros(len(labels), dtype=int)
    for label in np.unique(labels):
        members = np.flatnonzero(labels == label)
        spread = distance[np.ix_(members, members)].sum(axis=1)
        order = list(dict.fromkeys(owners[members[np.argsort(spread, kind="stable")]]))  # owners, best first
        for i in members:
            turn[i] = order.index(owners[i])
        size[members] = len(order)
    return turn, size


def alike(shapes: np.ndarray, threshold: float, owners) -> list[dict]:
    """For flagged segments' ``shapes`` (from ``segment_shapes``) and the recording each is
    of: {group, turn, size} each (``turns``)."""
    if len(shapes) == 0:
        return []
    d = distances(np.ascontiguousarray(shapes, dtype=float), np.ascontiguousarray(shapes, dtype=float))
    d = (d + d.T) / 2  # DTW is symmetric up to rounding; linkage wants it exactly
    np.fill_diagonal(d, 0.0)
    labels = groups(d, threshold)
    turn, size = turns(d, labels, owners)
    return [{"group": int(g), "turn": int(t), "size": int(s)} for g, t, s in zip(labels, turn, size)]
