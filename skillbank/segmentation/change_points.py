"""Segmentation of a demonstration into skills: change points of the TCP path.

Signal  the preprocessed positions, each channel standardised (zero mean, unit standard
        deviation), so metres or millimetres, and where in the workspace, do not matter.
Cost    the Gaussian-kernel (rbf) cost of the thesis, cost(a, b) = sum_i k_ii -
        (1 / (b - a)) sum_ij k_ij over the samples of [a, b), with k(x, y) = exp(-gamma
        |x - y|^2) and gamma = 1 / median |x_i - x_j|^2 (ruptures' median heuristic) on the
        standardised signal: the kernel has no unit either.
Penalty a segment's cost is a sum over its samples, so what a cut saves grows with the
        sampling rate: PELT's penalty is given in seconds, pen = penalty_s * rate_hz (the
        thesis' 100 and 140 at 100 Hz are 1.0 s and 1.4 s). One value then works at any
        rate, and, unlike a penalty per sample of the whole demonstration, at any length.
min_size in seconds (the thesis: 200 samples at 100 Hz = 2 s), so it holds at any rate.

pelt     ruptures' KernelCPD (C) at penalty ``pen`` (ruptures' own unit); ``pelt_reference`` is ruptures' Pelt
         (Python) for the tests and the benchmark, which check they agree.
binseg   binary segmentation for a given number of change points: ruptures' Binseg
         rule (split the segment whose best split gains most, until there are n), with
         every segment cost from a 2-D prefix sum of the kernel matrix: O(n) a split
         instead of ruptures' O(n^3); tested to give ruptures' change points.
merge_same_skill  with a classifier (``skillbank.learning.recognition``): neighbours it names as
         the same skill become one segment. The kernel cost cuts a long line or a circle
         (its halves lie in different places); the classifier does not see two skills there.
refine_by_score  then each change point moves, within ``refine_s``, to where the two
         segments it separates are each recognised most surely (the sum of their best
         decision scores): the kernel cost finds that a change happened, the classifier
         knows better where one skill ends, since the motion flows from one into the next.
duration_plausible  with the library's durations of each skill (skillbank.learning.calibration),
         segment_by_scores keeps only segments about as long as the skill they are named.
choose_n_changes  the automatic count: the elbow of the optimal cost against the number of
         change points (the point furthest below the chord from 0 to ``max_changes``).
Change points are sample indices into the signal (each starts a segment), ascending.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillbank.errors import SkillbankError
from skillbank.parameters import setting

MAX_BINSEG_SAMPLES = 12_000  # the kernel's prefix sums take 8 n^2 bytes (1.2 GB here)


class SegmentError(SkillbankError):
    pass


@dataclass(frozen=True)
class Segmentation:
    """Where one demonstration is cut and how: ``segment``'s answer (the kernel cost) and
    the base of ``Recognizer.segment``'s (skillbank.learning.recognition)."""

    change_points: tuple[int, ...]  # sample indices into the signal, each starts a segment, ascending
    change_points_s: tuple[float, ...]  # the same in s, on the clock of the signal's t
    method: str  # "pelt", "binseg" or "score"
    rate_hz: float  # of the signal
    min_size: int  # the shortest segment, samples
    gamma: float | None = None  # the rbf kernel's; None: no kernel cost ("score")
    penalty_s: float | None = None  # PELT's penalty; None: cut at a count of change points
    n_changes: int | None = None  # the count cut at; None: PELT by its penalty ("score": as many as pay)
    n_changes_chosen: bool = False  # True: the elbow chose n_changes (none was asked)


@dataclass(frozen=True)
class BoundaryScore:
    """Proposed change points against the true ones (``score_boundaries``)."""

    n_predicted: int  # change points proposed
    n_true: int  # true boundaries
    matched: int  # pairs of the two matched within the tolerance
    precision: float  # matched / n_predicted (1 when both are none)
    recall: float  # matched / n_true (1 when both are none)
    f1: float
    mean_abs_error_s: float  # of the matched pairs; nan without one
    count_right: bool  # n_predicted == n_true


@dataclass(frozen=True)
class SegmentConfig:
    method: str = setting(
        "pelt",
        "'pelt' (by a penalty) or 'binseg' (by a number of change points); 'score' "
        "(by the classifier's margins) needs a classifier",
    )
    # chosen on the default plan (the docs say how); the model's calibrated value replaces it
    penalty_s: float | None = setting(1.8, "PELT penalty; none: the elbow's count of change points", "s")
    merge_same_skill: bool = setting(True, "merge neighbours the classifier names alike (see merge_same_skill)")
    refine_s: float = setting(
        1.0, "with a classifier, change points move up to this far to its best cut (see refine_by_score); 0: not", "s"
    )
    n_changes: int | None = setting(None, "binseg: change points; none: the elbow's count")
    min_size_s: float = setting(2.0, "shortest segment (the thesis: 200 samples at 100 Hz)", "s")
    max_changes: int = setting(8, "the automatic count of change points looks no further")
    # method "score" (segment_by_scores): calibrate_segmentation sets these
    grid_s: float = setting(0.5, "'score': candidate cuts this far apart", "s")
    max_size_s: float | None = setting(None, "'score': longest segment; none: any", "s")
    segment_penalty: float = setting(
        2.0, "'score': a segment is worth its duration x its classification margin less this (margin x s)"
    )
    skill_duration_s: tuple[float, ...] | None = setting(
        None,
        "'score': how long each skill's templates last, in the classifier's class order; none: no per-skill bound",
        "s",
    )
    skill_duration_factor: tuple[float, float] = setting(
        (2.0, 1.5),
        "'score': a segment named skill k lasts from "
        "skill_duration_s[k] / the first to skill_duration_s[k] x the second",
    )


def standardise(xyz: np.ndarray) -> np.ndarray:
    """Each channel to zero mean and unit standard deviation (a constant channel: zeros)."""
    scale = xyz.std(axis=0)
    return (xyz - xyz.mean(axis=0)) / np.where(scale > 0, scale, 1.0)


def rbf_gamma(signal: np.ndarray, max_points: int = 2000) -> float:
    """1 / the median squared distance between samples (every k-th sample of long signals)."""
    from scipy.spatial.distance import pdist

    points = signal[:: max(1, len(signal) // max_points)]
    median = float(np.median(pdist(points, "sqeuclidean"))) if len(points) > 1 else 0.0
    return 1.0 / median if median > 0 else 1.0


def min_size_samples(min_size_s: float, rate_hz: float) -> int:
    return max(2, int(round(min_size_s * rate_hz)))


def _check(signal: np.ndarray, min_size: int) -> None:
    if not np.all(np.isfinite(signal)):
        raise SegmentError("the signal holds NaN or infinite samples")
    if len(signal) < 2 * min_size:
        raise SegmentError(f"{len(signal)} samples: too short for two segments of at least {min_size}")


def pelt(signal: np.ndarray, pen: float, min_size: int, gamma: float) -> list[int]:
    """Change points by PELT (ruptures' KernelCPD, in C) at penalty ``pen``."""
    import ruptures as rpt

    _check(signal, min_size)
    ends = rpt.KernelCPD(kernel="rbf", min_size=min_size, params={"gamma": gamma}).fit(signal).predict(pen=pen)
    return [int(e) for e in ends[:-1]]


def pelt_reference(signal: np.ndarray, pen: float, min_size: int, gamma: float, jump: int = 1) -> list[int]:
    """The same with ruptures' Pelt(model="rbf") in Python: slow, the reference."""
    import ruptures as rpt

    return (
        rpt.Pelt(model="rbf", min_size=min_size, jump=jump, params={"gamma": gamma}).fit(signal).predict(pen=pen)[:-1]
    )


def kernel_matrix(signal: np.ndarray, gamma: float) -> np.ndarray:
    """ruptures' CostRbf Gram matrix: exp(-clip(gamma d^2, 0.01, 100)), 1 on the diagonal."""
    from scipy.spatial.distance import pdist, squareform

    scaled = np.clip(gamma * pdist(signal, "sqeuclidean"), 1e-2, 1e2)
    K = squareform(np.exp(-scaled))  # exp of each pair once, not of both triangles
    np.fill_diagonal(K, 1.0)
    return K


class KernelCost:
    """cost(a, b) of any segments in O(1) from 2-D prefix sums of the kernel matrix."""

    def __init__(self, signal: np.ndarray, gamma: float):
        if len(signal) > MAX_BINSEG_SAMPLES:
            raise SegmentError(
                f"{len(signal)} samples: binary segmentation holds an n x n matrix, "
                f"so at most {MAX_BINSEG_SAMPLES}; downsample further or use PELT"
            )
        K = kernel_matrix(signal, gamma)
        self.diagonal = np.concatenate([[0.0], np.cumsum(np.diag(K))])
        self.block = np.zeros((len(K) + 1, len(K) + 1))
        for i in range(
            1, len(K)
        ):  # np.cumsum(K, axis=0), the same sums, row by row: cumsum strides down columns, 4x slower
            K[i] += K[i - 1]
        np.cumsum(K, axis=1, out=self.block[1:, 1:])

    def __call__(self, a, b):
        """Costs of [a, b) (arrays broadcast)."""
        B = self.block
        inner = B[b, b] - B[a, b] - B[b, a] + B[a, a]
        return self.diagonal[b] - self.diagonal[a] - inner / (b - a)


def binseg(
    signal: np.ndarray,
    n_changes: int,
    min_size: int,
    gamma: float,
    cost: KernelCost | None = None,
    best_split: dict | None = None,
) -> list[int]:
    """``n_changes`` change points by binary segmentation (fewer if no segment can be split).
    ``best_split``: the cache of each segment's best split (``min_size`` and ``cost`` alike),
    shared by the counts asked of one signal: n + 1 change points are n's and one more."""
    _check(signal, min_size)
    cost = cost or KernelCost(signal, gamma)
    n = len(signal)
    changes: list[int] = []
    best_split = {} if best_split is None else best_split  # segment -> (gain, where)
    while len(changes) < n_changes:
        bounds = [0, *changes, n]
        candidates = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            if (a, b) not in best_split:
                where = np.arange(a + min_size, b - min_size + 1)
                if len(where) == 0:
                    best_split[a, b] = (-np.inf, -1)
                else:
                    gains = cost(a, b) - cost(np.full_like(where, a), where) - cost(where, np.full_like(where, b))
                    i = int(np.argmax(gains))
                    best_split[a, b] = (float(gains[i]), int(where[i]))
            candidates.append(best_split[a, b])
        gain, where = max(candidates, key=lambda c: c[0])
        if where < 0:
            break
        changes = sorted([*changes, where])
    return changes


def optimal_costs(
    signal: np.ndarray, max_changes: int, min_size: int, gamma: float, cost: KernelCost | None = None
) -> np.ndarray:
    """The least total cost with k = 0 .. max_changes change points (ruptures' KernelCPD
    dynamic programme, one run for every k); inf where k segments do not fit."""
    import ruptures as rpt

    cost = cost or KernelCost(signal, gamma)
    n = len(signal)
    out = np.full(max_changes + 1, np.inf)
    out[0] = float(cost(0, n))
    fits = min(max_changes, n // min_size - 1)
    if fits >= 1:
        detector = rpt.KernelCPD(kernel="rbf", min_size=min_size, params={"gamma": gamma}).fit(signal)
        detector.predict(n_bkps=fits)
        for k in range(1, fits + 1):
            ends = np.array(detector.segmentations_dict[k])
            out[k] = float(np.sum(cost(np.concatenate([[0], ends[:-1]]), ends)))
    return out


def choose_n_changes(costs: np.ndarray) -> int:
    """The elbow: the count whose cost lies furthest below the straight line from 0 change
    points to the last count that fits (all costs normalised to [0, 1])."""
    finite = np.flatnonzero(np.isfinite(costs))
    last = int(finite.max())
    if last == 0 or costs[0] <= costs[last]:
        return 0
    k = np.arange(last + 1)
    normalised = (costs[: last + 1] - costs[last]) / (costs[0] - costs[last])
    below_chord = (1.0 - k / last) - normalised
    return int(np.argmax(below_chord)) if below_chord.max() > 0 else 0


def segment(t: np.ndarray, xyz: np.ndarray, config: SegmentConfig = SegmentConfig()) -> Segmentation:
    """Change points of one preprocessed demonstration (t s on a uniform grid, xyz (n, 3)),
    with the parameters used (``Segmentation``). "pelt" with a
    penalty: PELT; "pelt" without one: the optimal segmentation (KernelCPD's dynamic
    programme) with ``n_changes`` change points, or the elbow's count; "binseg": binary
    segmentation with ``n_changes``, or the elbow's count. Several configs of one
    demonstration: ``KernelSegmenter``."""
    _check_method(config)
    return KernelSegmenter(t, xyz).segment(config)


def _check_method(config: SegmentConfig) -> None:
    if config.method not in ("pelt", "binseg"):
        raise SegmentError(
            f"method must be 'pelt' or 'binseg', not {config.method!r}"
            + (" ('score' needs a classifier: Recognizer.segment)" if config.method == "score" else "")
        )


class KernelSegmenter:
    """``segment`` of one demonstration under several configs, the work they share done
    once: the standardised signal and its gamma, the kernel's prefix sums (n x n, for
    binseg and the elbow) and binseg's best split of each segment."""

    def __init__(self, t: np.ndarray, xyz: np.ndarray):
        if len(t) < 2:
            raise SegmentError(f"{len(t)} samples: nothing to segment")
        if not np.all(np.isfinite(xyz)):
            raise SegmentError("the signal holds NaN or infinite samples")
        self.t = t
        self.rate = 1.0 / float(np.median(np.diff(t)))
        self.signal = standardise(np.asarray(xyz, dtype=np.float64))
        self.gamma = rbf_gamma(self.signal)
        self._cost: KernelCost | None = None
        self._best_split: dict[int, dict] = {}  # min_size -> binseg's cache

    @property
    def cost(self) -> KernelCost:
        if self._cost is None:
            self._cost = KernelCost(self.signal, self.gamma)
        return self._cost

    def segment(self, config: SegmentConfig) -> Segmentation:
        _check_method(config)
        signal, gamma, rate = self.signal, self.gamma, self.rate
        min_size = min_size_samples(config.min_size_s, rate)
        penalty_s, n_changes, chosen = None, None, False
        if len(signal) < 2 * min_size:
            changes = []  # shorter than two of the shortest segments: one skill
        elif config.method == "pelt" and config.penalty_s is not None:
            changes = pelt(signal, config.penalty_s * rate, min_size, gamma)
            penalty_s = config.penalty_s
        else:
            n_changes, fits = config.n_changes, len(signal) // min_size - 1
            if n_changes is not None and not 0 <= n_changes <= fits:
                raise SegmentError(
                    f"{n_changes} change points do not fit in {len(signal)} samples "
                    f"with segments of at least {min_size} (at most {fits})"
                )
            if n_changes is None:
                n_changes = choose_n_changes(optimal_costs(signal, config.max_changes, min_size, gamma, self.cost))
                chosen = True
            if config.method == "binseg":
                changes = binseg(
                    signal, n_changes, min_size, gamma, self.cost, self._best_split.setdefault(min_size, {})
                )
            else:
                changes = _optimal(signal, n_changes, min_size, gamma)
        return Segmentation(
            change_points=tuple(int(c) for c in changes),
            change_points_s=tuple(round(float(self.t[c]), 6) for c in changes),
            method=config.method,
            rate_hz=rate,
            min_size=min_size,
            gamma=gamma,
            penalty_s=penalty_s,
            n_changes=n_changes,
            n_changes_chosen=chosen,
        )


def _optimal(signal, n_changes, min_size, gamma) -> list[int]:
    import ruptures as rpt

    if n_changes == 0:
        return []
    return (
        rpt.KernelCPD(kernel="rbf", min_size=min_size, params={"gamma": gamma})
        .fit(signal)
        .predict(n_bkps=n_changes)[:-1]
    )


def score_grid(n: int, rate: float, config: SegmentConfig) -> tuple[list[int], list[tuple[int, int]]]:
    """The candidate cuts of ``segment_by_scores`` (0 and n included) and every span between
    two of them that a segment may take (the whole demonstration always may)."""
    step = max(1, int(round(config.grid_s * rate)))
    points = [*range(0, n - step // 2, step), n] if n > step else [0, n]
    shortest = min_size_samples(config.min_size_s, rate)
    longest = np.inf if config.max_size_s is None else config.max_size_s * rate
    spans = [
        (a, b)
        for i, a in enumerate(points)
        for b in points[i + 1 :]
        if shortest <= b - a <= longest or (a, b) == (0, n)
    ]
    return points, spans


def segment_by_scores(
    n: int, rate: float, config: SegmentConfig, scores_of, points: list[int] | None = None, n_changes: int | None = None
) -> tuple[list[int], list[int]]:
    """Cut a demonstration of ``n`` samples into the segments a classifier recognises most
    surely: dynamic programming over the cuts of ``score_grid``, maximising the sum over
    segments of (duration s x margin) - segment_penalty, the margin being the best decision
    score less the second best (how surely the segment is one skill rather than another),
    with no two neighbours of the same skill. ``scores_of(spans)`` gives the decision scores,
    (n_spans, n_skills). ``points``: other candidate cuts than the grid's (a kernel
    segmentation's, say); ``n_changes``: exactly that many cuts (as many as fit), neighbours
    then free to share a skill. With ``config.skill_duration_s``, a span the classifier names
    skill k is a candidate segment only if it lasts within ``skill_duration_factor`` of k's
    templates (``duration_plausible``): squeezed to the library's length, a whole task or a
    skill with its neighbours can look like one long skill, surely, and a fragment like a
    long skill, neither of which a person would draw at that speed. The whole demonstration
    is a candidate if it lasts at most max_size_s (a single skill drawn slowly has no
    neighbour to swallow), or if no partition into plausible segments exists. Returns the
    change points and each segment's skill index."""
    if points is None:
        points, spans = score_grid(n, rate, config)
    else:
        points = sorted({0, n, *(int(p) for p in points if 0 < p < n)})
        spans = [(a, b) for i, a in enumerate(points) for b in points[i + 1 :]]
    if n_changes is not None:
        return _exactly(n, rate, config, scores_of, points, spans, min(n_changes, len(points) - 2))
    spans, margin, skill, n_skills = _candidate_segments(n, rate, config, scores_of, points, spans)
    return _best_chain(n, rate, config, scores_of, points, spans, margin, skill, n_skills)


def _margins(scores: np.ndarray) -> np.ndarray:
    """Each row's best decision score less its second best (the best alone with one skill)."""
    ranked = np.sort(scores, axis=1)
    return ranked[:, -1] - (ranked[:, -2] if scores.shape[1] > 1 else 0.0)


def _candidate_segments(
    n: int, rate: float, config: SegmentConfig, scores_of, points: list[int], spans: list[tuple[int, int]]
) -> tuple[list[tuple[int, int]], np.ndarray, np.ndarray, int]:
    """The spans ``segment_by_scores`` may make segments of, each with its margin and skill
    index (and the number of skills): those as long as the skill they are named, with
    ``config.skill_duration_s`` (the whole demonstration by the rules of segment_by_scores)."""
    if config.skill_duration_s is not None:
        # a span that lasts as long as no skill is never a segment, whatever it is named: not worth classifying
        lasts = np.zeros(len(spans), dtype=bool)
        for k in range(len(config.skill_duration_s)):
            lasts |= duration_plausible(spans, np.full(len(spans), k), rate, config)
        spans = [span for span, ok in zip(spans, lasts) if ok or span == (0, n)]
    scores = np.asarray(scores_of(spans), dtype=float)
    margin = _margins(scores)
    skill = scores.argmax(axis=1)
    plausible = duration_plausible(spans, skill, rate, config)
    if plausible is not None:
        whole = [s for s, span in enumerate(spans) if span == (0, n)]
        if whole:
            plausible[whole] = config.max_size_s is None or n / rate <= config.max_size_s + 1e-9
            if not _partition_exists(points, [span for span, ok in zip(spans, plausible) if ok]):
                plausible[whole] = True  # nothing plausible covers it: the whole demonstration stays one
        keep = np.flatnonzero(plausible)
        spans, margin, skill = [spans[s] for s in keep], margin[keep], skill[keep]
    return spans, margin, skill, scores.shape[1]


def _best_chain(
    n: int,
    rate: float,
    config: SegmentConfig,
    scores_of,
    points: list[int],
    spans: list[tuple[int, int]],
    margin: np.ndarray,
    skill: np.ndarray,
    n_skills: int,
) -> tuple[list[int], list[int]]:
    """The dynamic programme of ``segment_by_scores`` over the candidate ``spans``: the
    chain from 0 to n of the most worth, no two neighbours of the same skill."""
    where = {p: i for i, p in enumerate(points)}
    m, k = len(points), n_skills
    best = np.full((m, k), -np.inf)
    back: dict[tuple[int, int], tuple[int, int, int]] = {}
    for s, (a, b) in sorted(enumerate(spans), key=lambda item: item[1][1]):
        i, j, label = where[a], where[b], int(skill[s])
        value = (b - a) / rate * margin[s] - config.segment_penalty
        if i == 0:
            previous, before = 0.0, -1
        else:
            row = best[i].copy()
            row[label] = -np.inf  # neighbours are different skills
            before = int(np.argmax(row))
            previous = row[before]
        if previous + value > best[j, label]:
            best[j, label] = previous + value
            back[j, label] = (i, before, s)
    if not np.isfinite(best[m - 1]).any():  # no chain of plausible segments of different skills: one segment
        return [], [int(np.asarray(scores_of([(0, n)]), dtype=float)[0].argmax())]
    j, label = m - 1, int(np.argmax(best[m - 1]))
    changes, skills = [], []
    while j > 0:
        i, before, s = back[j, label]
        changes.append(points[i])
        skills.append(int(skill[s]))
        j, label = i, before
    return [c for c in changes[::-1] if c > 0], skills[::-1]


def duration_plausible(spans, skill, rate: float, config: SegmentConfig) -> np.ndarray | None:
    """For each (a, b) span named ``skill`` (class index), whether it lasts between
    ``skill_duration_s[skill] / skill_duration_factor[0]`` and ``skill_duration_s[skill] x
    skill_duration_factor[1]``; None without ``skill_duration_s`` (segment_by_scores then
    decides on the whole demonstration apart)."""
    if config.skill_duration_s is None:
        return None
    skill = np.asarray(skill, dtype=int)
    if len(skill) and skill.max() >= len(config.skill_duration_s):
        raise SegmentError(
            f"skill_duration_s gives {len(config.skill_duration_s)} skills' durations, "
            f"the classifier scores at least {skill.max() + 1}"
        )
    typical = np.asarray(config.skill_duration_s, dtype=float)[skill]
    duration = np.array([(b - a) / rate for a, b in spans], dtype=float).reshape(-1)
    faster, slower = config.skill_duration_factor
    return (duration >= typical / faster - 1e-9) & (duration <= typical * slower + 1e-9)


def _partition_exists(points: list[int], spans: list[tuple[int, int]]) -> bool:
    """Whether some chain of ``spans`` leads from the first point to the last."""
    reached = {points[0]}
    for a, b in sorted(spans, key=lambda span: span[1]):
        if a in reached:
            reached.add(b)
    return points[-1] in reached


def _exactly(n, rate, config, scores_of, points, spans, n_changes) -> tuple[list[int], list[int]]:
    """``segment_by_scores`` with exactly ``n_changes`` cuts among ``points``."""
    scores = np.asarray(scores_of(spans), dtype=float)
    margin = _margins(scores)
    value = {span: (span[1] - span[0]) / rate * margin[s] for s, span in enumerate(spans)}
    skill = {span: int(scores[s].argmax()) for s, span in enumerate(spans)}
    best = {(0, 0): (0.0, None)}  # (point, segments so far) -> (worth, previous point)
    for b in points[1:]:
        for k in range(1, n_changes + 2):
            options = [
                (best[a, k - 1][0] + value[a, b], a) for a in points if a < b and (a, k - 1) in best and (a, b) in value
            ]
            if options:
                best[b, k] = max(options)
    if (n, n_changes + 1) not in best:
        return [], [skill[0, n]]
    bounds, k = [n], n_changes + 1
    while k > 0:
        bounds.append(best[bounds[-1], k][1])
        k -= 1
    bounds = bounds[::-1]
    return bounds[1:-1], [skill[a, b] for a, b in zip(bounds[:-1], bounds[1:])]


def merge_same_skill(changes: list[int], n: int, skill_of) -> list[int]:
    """Drop the change point between two neighbouring segments ``skill_of(a, b)`` names
    alike, leftmost first, naming the merged segment afresh each time, until no two
    neighbours share a skill."""
    bounds = [0, *changes, n]
    skills = [skill_of(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
    i = 0
    while i < len(skills) - 1:
        if skills[i] == skills[i + 1]:
            del bounds[i + 1]
            skills[i : i + 2] = [skill_of(bounds[i], bounds[i + 1])]
            i = max(0, i - 1)  # the merged segment may now match its left neighbour
        else:
            i += 1
    return bounds[1:-1]


def refine_by_score(changes: list[int], n: int, min_size: int, reach: int, step: int, best_scores) -> list[int]:
    """Each change point in turn (left to right) moved to the candidate within ``reach``
    samples (every ``step``) that maximises the summed ``best_scores`` of its two segments,
    the nearest of equals; ``best_scores(spans)`` gives one score per (a, b) span.
    Segments keep ``min_size``."""
    changes = list(changes)
    for i, c in enumerate(changes):
        a, b = changes[i - 1] if i else 0, changes[i + 1] if i + 1 < len(changes) else n
        candidates = sorted(
            (x for x in range(c - reach, c + reach + 1, step) if x - a >= min_size and b - x >= min_size),
            key=lambda x: abs(x - c),
        )  # argmax takes the first of equals: the nearest
        if candidates:
            scores = np.asarray(best_scores([(a, x) for x in candidates] + [(x, b) for x in candidates]))
            changes[i] = candidates[int(np.argmax(scores[: len(candidates)] + scores[len(candidates) :]))]
    return changes


def score_boundaries(predicted_s, truth_s, tolerance_s: float = 1.0) -> BoundaryScore:
    """Proposed change points against the true ones (s): pairs matched one to one, nearest
    first, within ``tolerance_s``; precision, recall, F1, the mean absolute error of the
    matched pairs (s) and whether the count is right."""
    from scipy.optimize import linear_sum_assignment

    predicted, truth = np.asarray(predicted_s, dtype=float), np.asarray(truth_s, dtype=float)
    matched = np.zeros(0)
    if len(predicted) and len(truth):
        distance = np.abs(predicted[:, None] - truth[None, :])
        rows, cols = linear_sum_assignment(np.where(distance <= tolerance_s, distance, 1e9))
        matched = distance[rows, cols][distance[rows, cols] <= tolerance_s]
    precision = len(matched) / len(predicted) if len(predicted) else float(len(truth) == 0)
    recall = len(matched) / len(truth) if len(truth) else float(len(predicted) == 0)
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return BoundaryScore(
        n_predicted=len(predicted),
        n_true=len(truth),
        matched=len(matched),
        precision=precision,
        recall=recall,
        f1=f1,
        mean_abs_error_s=float(matched.mean()) if len(matched) else float("nan"),
        count_right=len(predicted) == len(truth),
    )


def online_segment(t: np.ndarray, xyz: np.ndarray, classify, min_size_s: float = 2.0, step_s: float = 0.5) -> list[int]:
    """The growing-window method the thesis tried and set aside, kept as a baseline: grow a
    window from the current segment's start by ``step_s``; while ``classify(window)``
    ((skill, novel) of a (n, 3) piece) names the same known skill, the window is one skill;
    when it names another or calls it new, cut where it last did not and start again there.
    An early wrong cut moves every later window (errors propagate), and the last skill
    only shows if the window before it changes its answer."""
    rate = 1.0 / float(np.median(np.diff(t)))
    min_size, step = min_size_samples(min_size_s, rate), max(1, int(round(step_s * rate)))
    changes, start, n = [], 0, len(xyz)
    while start + min_size <= n:
        label, good_end, end = None, None, start + min_size
        while end <= n:
            skill, novel = classify(xyz[start:end])
            if label is None and not novel:
                label = skill
            elif label is not None and (skill != label or novel):
                break
            if label is not None:
                good_end = end
            end += step
        if end > n or good_end is None or n - good_end < min_size:
            break  # the rest is one skill (or none the classifier knows)
        changes.append(good_end)
        start = good_end
    return changes
