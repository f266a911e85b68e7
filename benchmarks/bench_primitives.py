"""Our movement primitives beside a maintained DMP library: movement_primitives' DMP (DFKI).

Every template of the default plan's skill library (centred, as the library keeps them,
with its duration), fitted by each with the same number of basis functions and rolled out
at 1 kHz from the template's start to its end over its duration (ours without its
minimum-jerk correction of the end, `exact_end=False`: the DMP alone). Then each drawn at
twice its size from the same start (the template scaled about its start: ours is told the
size, theirs can only be given the goal the scaled shape ends at: its forcing term keeps
the template's amplitude, so only the spring toward the goal follows the new scale).
Printed per skill: how far each path is from the template (RMS, % of the template's size
at that scale, on the same 1 kHz grid), and the median time of fit + rollout, with the ratios.
Needs `make run` first (SKILLBANK_HOME, default datasets/).

    python benchmarks/bench_primitives.py [--repeats 3]
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from movement_primitives.dmp import DMP  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from timing import median_time  # noqa: E402  (benchmarks/timing.py, beside this script)

from skillbank.execution.primitives import RATE_HZ, basis_count, fit_primitive, path_size  # noqa: E402
from skillbank.home import Home  # noqa: E402
from skillbank.lake import SKILL_LIBRARY, table_path  # noqa: E402
from skillbank.learning.library import series_of  # noqa: E402


def at_rate(template: np.ndarray, duration_s: float) -> np.ndarray:
    """The template on the 1 kHz grid of its duration."""
    n = int(round(duration_s * RATE_HZ)) + 1
    at = np.linspace(0, len(template) - 1, n)
    return np.column_stack([np.interp(at, np.arange(len(template)), template[:, k]) for k in range(3)])


def ours(skill: str, template: np.ndarray, duration_s: float, scale: float = 1.0) -> np.ndarray:
    primitive = fit_primitive(skill, [template], [duration_s])
    end = template[0] + scale * (template[-1] - template[0])
    return primitive.rollout(template[0], scale * path_size(template), duration_s, end=end, exact_end=False)


def theirs(template: np.ndarray, duration_s: float, n_basis: int, scale: float = 1.0) -> np.ndarray:
    dmp = DMP(3, execution_time=duration_s, dt=1.0 / RATE_HZ, n_weights_per_dim=n_basis)
    dmp.imitate(np.linspace(0, duration_s, len(template)), template)
    dmp.configure(start_y=template[0], goal_y=template[0] + scale * (template[-1] - template[0]))
    return dmp.open_loop()[1]


def error_pct(path: np.ndarray, reference: np.ndarray) -> float:
    n = min(len(path), len(reference))  # the library's grid may end a sample apart
    return float(100 * np.sqrt(np.mean(np.sum((path[:n] - reference[:n]) ** 2, axis=1))) / path_size(reference))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    library = pd.read_parquet(table_path(Home.from_env().lake, SKILL_LIBRARY))
    rows = []
    for (skill, duration), template in zip(
        library[["skill", "duration_s"]].itertuples(index=False), series_of(library)
    ):
        reference, n_basis = at_rate(template, duration), basis_count(duration)
        our_s, our_path = median_time(functools.partial(ours, skill, template, duration), args.repeats)
        their_s, their_path = median_time(functools.partial(theirs, template, duration, n_basis), args.repeats)
        doubled = reference[0] + 2.0 * (reference - reference[0])
        rows.append(
            {
                "skill": skill,
                "ours_pct": error_pct(our_path, reference),
                "theirs_pct": error_pct(their_path, reference),
                "ours_x2_pct": error_pct(ours(skill, template, duration, 2.0), doubled),
                "theirs_x2_pct": error_pct(theirs(template, duration, n_basis, 2.0), doubled),
                "ours_s": our_s,
                "theirs_s": their_s,
            }
        )
    table = pd.DataFrame(rows).groupby("skill").median()
    print(f"{len(rows)} templates of {len(table)} skills, basis functions as ours choose them (median per skill)")
    print(f"  {'':16s} {'RMS error, % of size':^22s} {'at twice the size':^22s} {'fit + rollout, ms':^22s}")
    print(f"  {'skill':16s}" + f" {'ours':>10s} {'theirs':>11s}" * 3)
    for skill, r in table.iterrows():
        print(
            f"  {skill:16s} {r.ours_pct:10.2f} {r.theirs_pct:11.2f} {r.ours_x2_pct:10.2f} {r.theirs_x2_pct:11.2f} "
            f"{1e3 * r.ours_s:10.1f} {1e3 * r.theirs_s:11.1f}"
        )
    every = pd.DataFrame(rows).median(numeric_only=True)
    print(
        f"  all templates, medians: error ours {every.ours_pct:.2f} %, theirs {every.theirs_pct:.2f} %; at twice the "
        f"size ours {every.ours_x2_pct:.2f} %, theirs {every.theirs_x2_pct:.2f} %; fit + rollout ours "
        f"{1e3 * every.ours_s:.1f} ms, theirs {1e3 * every.theirs_s:.1f} ms "
        f"(theirs / ours {every.theirs_s / every.ours_s:.1f}x)"
    )


if __name__ == "__main__":
    main()
