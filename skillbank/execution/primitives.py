"""Movement primitives of the library's skills: one discrete Dynamic Movement Primitive per
skill, fitted to its templates, that draws the skill from a given start to a given end at
a given size and duration, sampled at 1 kHz, in the base frame ``fr3_link0`` (m, s).

The DMP is Ijspeert et al.'s (2013, Neural Computation 25(2), eq. 2.1-2.3), one
transformation system per Cartesian axis sharing one canonical system:

    tau z' = alpha_z (beta_z (g - y) - z) + s f(x),   tau y' = z,   tau x' = -alpha_x x
    f(x) = x sum_i psi_i(x) w_i / sum_i psi_i(x),      psi_i(x) = exp(-h_i (x - c_i)^2)

with one change: the forcing term is scaled by the skill's size s (m: the diagonal of the
box its path fills, as task programs measure it) instead of by g - y0 on each axis. A
circle ends where it began (g = y0) and up-down in z returns to its height, so the
original factor would flatten them; one factor for all axes keeps the shape's proportions.
Weights describe the shape at size 1 and on the phase of a unit duration, so templates of
one skill drawn at other sizes and speeds are averaged in weight space.

The transformation system is linear in (y, z) driven by the known s f(x(t)), so it is
integrated exactly for a forcing linear between samples (first-order hold), not by Euler
steps, and the weights are fitted by least squares on positions through its response,
constrained to start without acceleration and to end at rest at the goal. Sent to another
end than its templates', a DMP arrives a little off (what is left of its spring's
transient); that residual is taken away by a minimum-jerk ramp, so a chained next skill
starts exactly where this one ended.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from skillbank.errors import PrimitiveError
from skillbank.learning.library import channels_of, series_of
from skillbank.parameters import setting

# Ijspeert et al. 2013's gains: beta_z = alpha_z / 4 makes the spring critically damped
ALPHA_Z = 25.0
BETA_Z = ALPHA_Z / 4.0
ALPHA_X = ALPHA_Z / 3.0
RATE_HZ = 1000.0  # the FR3's control rate (FCI), and the rate of every recording
# Alignments that keep a template's direction in the base frame: "svd" rotates each
# template onto its principal axes, so its x, y, z are no directions the robot can draw.
EXECUTABLE_ALIGNMENTS = ("none", "centre")


@dataclass(frozen=True)
class PrimitiveConfig:
    # 8 per second follow strokes of a second or so and their stops, not the 8-12 Hz tremor
    # of the hand (20 per second learn it: accelerations three times the shape's)
    basis_per_s: float = setting(
        8.0, "Gaussian basis functions per axis per second of the skill's mean template duration", "1/s"
    )
    min_basis: int = setting(10, "basis functions per axis at least, however short the skill")
    basis_overlap: float = setting(1.0, "width of each Gaussian in units of the spacing of their centres")
    ridge: float = setting(1e-6, "ridge penalty of the least-squares fit, on regressors of unit norm")


def basis_count(duration_s: float, config: PrimitiveConfig = PrimitiveConfig()) -> int:
    """Basis functions per axis of a skill whose templates last ``duration_s`` on average."""
    return max(config.min_basis, int(np.ceil(config.basis_per_s * duration_s)))


def _basis_centres_and_widths(n_basis: int, config: PrimitiveConfig) -> tuple[np.ndarray, np.ndarray]:
    # centres equally spaced in time (not in phase, which decays exponentially), widths
    # so that neighbours overlap alike at the start and at the end of the movement
    centres = np.exp(-ALPHA_X * np.linspace(0.0, 1.0, n_basis))
    spacing = np.abs(np.gradient(centres)) * config.basis_overlap
    return centres, 1.0 / (2.0 * spacing**2)


def _features(phase: np.ndarray, n_basis: int, config: PrimitiveConfig) -> np.ndarray:
    """(n, n_basis): x psi_i(x) / sum_j psi_j(x), the forcing term's regressors."""
    centres, widths = _basis_centres_and_widths(n_basis, config)
    psi = np.exp(-widths * (phase[:, None] - centres) ** 2)
    return phase[:, None] * psi / np.maximum(psi.sum(axis=1, keepdims=True), 1e-300)


def path_size(path: np.ndarray) -> float:
    """Diagonal (units of path) of the box a path (n, 3) fills: a task program's size_m."""
    return float(np.linalg.norm(path.max(axis=0) - path.min(axis=0)))


@dataclass(frozen=True)
class SkillPrimitive:
    """A skill's DMP: ``weights`` (3, n_basis) of the forcing term at size 1 on the phase of
    a unit duration, the templates' mean start-to-end displacement at size 1
    (``displacement``, base frame) and mean duration (s), and how many templates it averages."""

    skill: str
    weights: np.ndarray
    displacement: np.ndarray
    duration_s: float
    n_templates: int
    config: PrimitiveConfig = PrimitiveConfig()

    def rollout(
        self,
        start: np.ndarray,
        size_m: float,
        duration_s: float,
        end: np.ndarray | None = None,
        rate_hz: float = RATE_HZ,
        exact_end: bool = True,
    ) -> np.ndarray:
        """Positions (n, 3) m at ``rate_hz`` from ``start`` (exactly) to ``end`` (exactly with
        ``exact_end``; the DMP's own approach without), the shape at ``size_m`` drawn in
        ``duration_s``; n = round(duration_s * rate_hz) + 1. ``end`` defaults to the
        templates' mean displacement at this size."""
        if not (np.isfinite(size_m) and size_m > 0 and np.isfinite(duration_s) and duration_s > 0):
            raise PrimitiveError(f"{self.skill}: size {size_m} m and duration {duration_s} s must be > 0")
        start = np.asarray(start, dtype=float)
        end = start + size_m * self.displacement if end is None else np.asarray(end, dtype=float)
        n = int(round(duration_s * rate_hz)) + 1
        t = np.arange(n) / rate_hz
        phase = np.exp(-ALPHA_X * t / duration_s)
        forcing = size_m * _features(phase, self.weights.shape[1], self.config) @ self.weights.T
        y = transformation_response(forcing, start, end, duration_s, 1.0 / rate_hz)
        if exact_end:
            y += (end - y[-1]) * minimum_jerk(t / t[-1] if n > 1 else t)[:, None]
        return y


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress 0..1 at fractions u of a movement (Flash & Hogan 1985)."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def _system_matrix(tau: float) -> np.ndarray:
    """A of one axis' transformation system, state (y - g, z): state' = A state + (0, f / tau)."""
    return np.array([[0.0, 1.0 / tau], [-ALPHA_Z * BETA_Z / tau, -ALPHA_Z / tau]])


def _hold_gains(tau: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Gamma0, Gamma1): with the forcing linear between samples (first-order hold),
    state[k+1] = Phi state[k] + Gamma0 f[k] + Gamma1 (f[k+1] - f[k])."""
    from scipy.linalg import expm

    m = np.zeros((4, 4))
    m[:2, :2], m[:2, 2], m[2, 3] = _system_matrix(tau) * dt, np.array([0.0, dt / tau]), 1.0
    e = expm(m)
    return e[:2, 2], e[:2, 3]


def _state_response(forcing: np.ndarray, error0: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """States (n, 2, m), (y - g, z) each, of m transformation systems driven by ``forcing``
    (n, m) sampled every ``dt`` s from y - g = ``error0`` (m,) at rest; exact for a forcing
    linear between samples."""
    n, m = forcing.shape
    # critically damped: A + omega I is nilpotent, so Phi^k = exp(-omega k dt) (I + (A + omega I) k dt)
    omega = ALPHA_Z / (2.0 * tau)
    k_dt = np.arange(n) * dt
    nilpotent = _system_matrix(tau) + omega * np.eye(2)
    powers = np.exp(-omega * k_dt)[:, None, None] * (np.eye(2) + k_dt[:, None, None] * nilpotent)  # Phi^k
    out = powers[:, :, 0, None] * error0  # from rest: the initial state is (error0, 0)
    if n > 1:
        gamma0, gamma1 = _hold_gains(tau, dt)
        # state[k] = Phi^k state[0] + sum_{j<k} Phi^(k-1-j) ((Gamma0 - Gamma1) f[j] + Gamma1 f[j+1]):
        # two convolutions per state component, by FFT
        size = 1 << int(np.ceil(np.log2(2 * n)))
        held, ahead = np.fft.rfft(forcing, size, axis=0), np.fft.rfft(forcing[1:], size, axis=0)
        for row in range(2):
            spectrum = np.fft.rfft(powers[:, row] @ (gamma0 - gamma1), size)[:, None] * held
            spectrum += np.fft.rfft(powers[:, row] @ gamma1, size)[:, None] * ahead
            out[1:, row] += np.fft.irfft(spectrum, size, axis=0)[: n - 1]
    return out


def transformation_response(
    forcing: np.ndarray, start: np.ndarray, goal: np.ndarray, tau: float, dt: float
) -> np.ndarray:
    """Positions y (n, m) of m transformation systems driven by ``forcing`` (n, m) sampled
    every ``dt`` s, from rest at ``start`` (m,) toward ``goal`` (m,); exact for a forcing
    that is linear between samples."""
    goal = np.asarray(goal, dtype=float)
    error0 = np.asarray(start, dtype=float) - goal
    return _state_response(np.asarray(forcing, dtype=float), error0, tau, dt)[:, 0] + goal


def fit_weights(path: np.ndarray, n_basis: int, config: PrimitiveConfig = PrimitiveConfig()) -> np.ndarray:
    """Weights (3, ``n_basis``) with which the DMP, from rest at path[0] toward path[-1] over a
    unit duration, follows ``path`` (n, 3, sampled evenly) closest in the least-squares
    sense, starting with no acceleration and ending at rest (no velocity, no acceleration)
    at path[-1].

    The fit is on positions, through the system's own response to each basis function,
    rather than on a forcing term computed from the template's second derivative: a
    template trimmed of its rest neither starts nor ends at rest (the robot must), and
    twice-differentiated tremor is noise. The ridge (``config.ridge``, on regressors of
    unit norm) keeps neighbouring weights from cancelling each other's large values.
    """
    n = len(path)
    dt = 1.0 / (n - 1)
    features = _features(np.exp(-ALPHA_X * np.arange(n) * dt), n_basis, config)
    responses = _state_response(features, np.zeros(n_basis), 1.0, dt)  # (n, 2, n_basis)
    free = _state_response(np.zeros_like(path), path[0] - path[-1], 1.0, dt)  # (n, 2, 3)
    norms = np.maximum(np.linalg.norm(responses[:, 0], axis=0), 1e-300)
    design = responses[:, 0] / norms
    # equality constraints (tau = 1): f(0) = -alpha_z beta_z (g - y0) is no acceleration at
    # the start; at the end y = g, z = 0 and f = 0 is rest
    constraints = np.vstack([features[0], features[-1], responses[-1, 0], responses[-1, 1]]) / norms
    targets = np.vstack([-ALPHA_Z * BETA_Z * (path[-1] - path[0]), np.zeros(3), -free[-1, 0], -free[-1, 1]])
    k = n_basis
    kkt = np.block([[design.T @ design + config.ridge * np.eye(k), constraints.T], [constraints, np.zeros((4, 4))]])
    rhs = np.vstack([design.T @ (path - path[-1] - free[:, 0]), targets])
    return (np.linalg.solve(kkt, rhs)[:k] / norms[:, None]).T


MIN_TEMPLATE_SAMPLES = 10  # fewer samples show no shape to fit


def fit_primitive(
    skill: str, templates: list[np.ndarray], durations_s: list[float], config: PrimitiveConfig = PrimitiveConfig()
) -> SkillPrimitive:
    """The DMP of ``skill`` from its templates (each (n, 3), any unit and position, base
    frame directions) and their durations (s): each brought to size 1, fitted, and the
    weights averaged."""
    if not templates:
        raise PrimitiveError(f"{skill}: no template")
    weights, displacements = [], []
    n_basis = basis_count(float(np.mean(durations_s)), config)
    for path, duration in zip(templates, durations_s):
        path = np.asarray(path, dtype=float)
        size = path_size(path) if len(path) >= MIN_TEMPLATE_SAMPLES else 0.0
        if not (size > 0 and duration > 0):
            raise PrimitiveError(
                f"{skill}: a template of {len(path)} samples, {duration} s, size {size}: it must move, "
                f"last > 0 s and have >= {MIN_TEMPLATE_SAMPLES} samples"
            )
        unit = (path - path[0]) / size
        # the phase (and so the weights) is on a unit duration: durations differ between templates
        weights.append(fit_weights(unit, n_basis, config))
        displacements.append(unit[-1])
    return SkillPrimitive(
        skill=skill,
        weights=np.mean(weights, axis=0),
        displacement=np.mean(displacements, axis=0),
        duration_s=float(np.mean(durations_s)),
        n_templates=len(templates),
        config=config,
    )


def library_primitives(library: pd.DataFrame, config: PrimitiveConfig = PrimitiveConfig()) -> dict[str, SkillPrimitive]:
    """{skill: its DMP} from a skill library table (``skillbank.learning.library``) of
    position channels x, y, z in an alignment that keeps directions."""
    if library.empty:
        return {}
    channels = channels_of(library)
    if channels != ("x", "y", "z"):
        raise PrimitiveError(f"the library's channels are {','.join(channels)}: a movement needs x, y, z positions")
    alignment = set(library["alignment"])
    if not alignment <= set(EXECUTABLE_ALIGNMENTS):
        raise PrimitiveError(
            f"the library's alignment is {', '.join(sorted(alignment))}: its templates have no direction in "
            f"the base frame to execute (one of {EXECUTABLE_ALIGNMENTS} does)"
        )
    out = {}
    for skill, rows in library.groupby("skill", sort=True):
        series = series_of(rows)
        out[str(skill)] = fit_primitive(str(skill), list(series), rows["duration_s"].astype(float).tolist(), config)
    return out
