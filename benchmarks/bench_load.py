"""Load: 1,000 recordings dropped into the inbox at once, and a library of 100 skills.

Issue #8, item 4. Three measurements, in one run:
  register  1,000 distinct MCAP files (8 simulated recordings of the default plan, each
            copy re-stamped an hour later and its TCP path perturbed, written with the
            project's writer: each file has its own hash) in a temporary home's inbox; the
            real ``recordings_sensor`` evaluated tick by tick against a real Dagster
            instance, its partition requests applied, until it has nothing new. Seconds per
            tick (a tick must stay well under Dagster's 60 s), ticks, files per second.
  process   the sensor's run requests executed in process, as the daemon would launch
            them: raw_recording, trajectories, preprocessed, BATCH recordings per run.
            Recordings per minute and the peak RSS of each run (sampled): memory bounded
            by the batch, not growing with the count.
  train     Detach-ROCKET (MINIROCKET + SFD) and the LOF novelty detector on synthetic
            libraries of 11, 30 and 100 skills x 5 templates x 100 augmentations (5,500,
            15,000 and 50,000 series), each fit in a process of its own: fit time and
            peak RSS (the process's high-water mark, and sampled during the fit).
The 1,000 files, and the library, are made before anything is timed.

    python benchmarks/bench_load.py [--recordings 1000] [--process 1000] [--skills 11 30 100] [--quick]
"""

from __future__ import annotations

import argparse
import gc
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skillbank.home import BUNDLED_PLANS, Home  # noqa: E402
from skillbank.lake import PREPROCESSED, RAW_RECORDING, TRAJECTORIES, recording_tables, table_path  # noqa: E402

SOURCES = 8  # simulated recordings the copies are made from: every 12th of the default plan
PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE


class PeakRSS:
    """The largest resident set size of this process while the block runs, sampled every 20 ms."""

    def __enter__(self):
        self.start = self.peak = rss_bytes()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def _sample(self):
        while not self._stop.wait(0.02):
            self.peak = max(self.peak, rss_bytes())

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, rss_bytes())


def max_rss_bytes() -> int:
    """This process's high-water RSS: VmHWM, what getrusage's ru_maxrss reports, except that
    ru_maxrss keeps the forking parent's RSS across exec (a fit started by a benchmark that
    has processed recordings would report the parent's 1-2 GiB)."""
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmHWM:"))


# -- the 1,000 files ------------------------------------------------------------------


def simulate_sources(folder: Path) -> list[Path]:
    from skillbank.sim.plan import expand, load_plan
    from skillbank.sim.session import simulate_plan

    specs = expand(load_plan(BUNDLED_PLANS / "thesis.yaml"))
    picks = specs[:: len(specs) // SOURCES][:SOURCES]
    return [r.path for r in simulate_plan(picks, folder, workers=2)]


def _write_copies(args) -> int:
    """Copies ``indices`` of the sources into ``inbox``: re-stamped, perturbed, renamed."""
    sources, inbox, indices = args
    from skillbank.recordings.bag import read_recording, write_recording

    recordings = [read_recording(p) for p in sources]
    size = 0
    for i in indices:
        rec = recordings[i % len(recordings)]
        name = f"lab-{i:04d}-{rec.path.stem}"
        rng = np.random.default_rng(i)
        log = replace(
            rec.state, tcp_position=rec.state.tcp_position + rng.normal(0, 1e-4, rec.state.tcp_position.shape)
        )
        start_ns = int(rec.stamp_ns[0]) + (i + 1) * 3600 * 10**9  # i + 1 hours after its source
        path = write_recording(Path(inbox) / f"{name}.mcap", log, start_ns, {**rec.ground_truth, "recording_id": name})
        size += path.stat().st_size
    return size


def drop_recordings(home: Home, n: int, scratch: Path) -> int:
    """``n`` distinct recordings in ``home.inbox``, as if a lab had copied them in at once; bytes."""
    sources = simulate_sources(scratch)
    home.inbox.mkdir(parents=True, exist_ok=True)
    parts = [(sources, home.inbox, range(k, n, 2)) for k in range(2)]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        return sum(pool.map(_write_copies, parts))


# -- registration: the sensor, tick by tick -----------------------------------------------


def register(home: Home, instance) -> dict:
    """Evaluate ``recordings_sensor`` until it has nothing new; apply each tick's partition
    requests to the instance as the daemon does (a direct call does not)."""
    import dagster as dg

    from assets.resources import SkillbankHome
    from pipelines.definitions import defs
    from pipelines.sensors import recordings_sensor

    ticks, requests, added = [], [], []
    while True:
        context = dg.build_sensor_context(
            instance=instance, definitions=defs, resources={"home": SkillbankHome(root=str(home.root))}
        )
        t0 = time.perf_counter()
        result = recordings_sensor(context)
        seconds = time.perf_counter() - t0
        if isinstance(result, dg.SkipReason):
            ticks.append({"seconds": seconds, "added": 0, "runs": 0, "skip": result.skip_message})
            break
        keys = [k for r in result.dynamic_partitions_requests for k in r.partition_keys]
        instance.add_dynamic_partitions("recordings", keys)
        ticks.append({"seconds": seconds, "added": len(keys), "runs": len(result.run_requests), "keys": keys})
        requests += result.run_requests
        added += keys
    return {"ticks": ticks, "requests": requests, "added": added}


# -- processing: the sensor's runs, in process ----------------------------------------------


def execute(job, instance, request, run_config) -> tuple[str, bool]:
    """One run request in process, as ``skillbank run`` does. The result is dropped here: it
    holds every output of the run (execute_in_process captures them), and kept while the
    next run executes it made that run's peak ~1 GiB higher."""
    result = job.execute_in_process(
        instance=instance,
        asset_selection=list(request.asset_selection),
        run_config=run_config,
        tags=request.tags,
        partition_key=request.partition_key,
        raise_on_error=False,
    )
    return result.run_id, result.success


def process(home: Home, instance, requests: list, limit: int) -> dict:
    """Execute the sensor's run requests in order, as the daemon would launch them, until
    ``limit`` recordings are processed: per run its recordings, seconds, seconds per asset
    and the peak RSS of this process (sampled)."""
    from pipelines.app.runner import QUIET
    from pipelines.definitions import defs

    job = defs.resolve_implicit_global_asset_job_def()
    runs, done = [], 0
    for request in requests:
        if done >= limit:
            break
        first = request.tags.get("dagster/asset_partition_range_start", request.partition_key)
        last = request.tags.get("dagster/asset_partition_range_end", request.partition_key)
        ordered = instance.get_dynamic_partitions("recordings")
        n = ordered.index(last) - ordered.index(first) + 1
        gc.collect()  # a daemon starts each run in a process of its own: start from a clean heap at least
        with PeakRSS() as rss:
            t0 = time.perf_counter()
            run_id, success = execute(job, instance, request, QUIET)
            seconds = time.perf_counter() - t0
        steps = {s.step_key: s.end_time - s.start_time for s in instance.get_run_step_stats(run_id)}
        runs.append(
            {
                "recordings": n,
                "seconds": seconds,
                "success": success,
                "steps_s": steps,
                "rss_start_bytes": rss.start,
                "rss_peak_bytes": rss.peak,
            }
        )
        done += n
        print(
            f"  run {len(runs)}: {first} .. {last}: {n} recordings in {seconds:.1f} s, "
            f"peak RSS {rss.peak / 2**30:.2f} GiB{'' if success else ', FAILED'}",
            flush=True,
        )
    return {"runs": runs, "recordings": done, "max_rss_bytes": max_rss_bytes()}


def plain_work(home: Home, keys: list[str], scratch: Path) -> dict:
    """The baseline: the same per-recording work as plain calls, no Dagster: the catalogue
    row, the trajectory, the preprocessed table, each written as zstd Parquet atomically
    (as the IO manager does) and the trajectory read back for preprocessing. Seconds per
    recording, by asset."""
    import io

    import pandas as pd

    from skillbank.io import atomic_write_bytes
    from skillbank.learning.preprocess import preprocess
    from skillbank.recordings.catalog import describe
    from skillbank.recordings.registry import Registry
    from skillbank.recordings.trajectory import load_trajectory

    def write(table: pd.DataFrame, path: Path) -> None:
        buffer = io.BytesIO()
        table.to_parquet(buffer, index=False, compression="zstd")
        atomic_write_bytes(path, buffer.getvalue())

    entries = {e["key"]: (home.root / rel, e["sha256"]) for rel, e in Registry(home).load().items()}
    seconds = {RAW_RECORDING: 0.0, TRAJECTORIES: 0.0, PREPROCESSED: 0.0}
    for key in keys:
        path, sha = entries[key]
        t0 = time.perf_counter()
        write(pd.DataFrame([describe(key, path, sha)]), table_path(scratch, RAW_RECORDING, key))
        t1 = time.perf_counter()
        write(load_trajectory(key, path)[0], table_path(scratch, TRAJECTORIES, key))
        t2 = time.perf_counter()
        table = pd.read_parquet(table_path(scratch, TRAJECTORIES, key))
        t, xyz = preprocess(table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy())
        write(
            pd.DataFrame({"recording_id": key, "t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}),
            table_path(scratch, PREPROCESSED, key),
        )
        t3 = time.perf_counter()
        for asset, dt in zip(seconds, (t1 - t0, t2 - t1, t3 - t2)):
            seconds[asset] += dt
    return {asset: dt / len(keys) for asset, dt in seconds.items()}


# -- training: synthetic libraries ------------------------------------------------------------

TEMPLATES, RATE_HZ, LENGTH = 5, 100.0, 710  # the default plan's library length


def skill_paths(n_skills: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Paths (k, 3) in metres from their start: the simulator's 11 skills, then (beyond them)
    procedural ones: a random smooth curve per skill, three harmonics of random sine and
    cosine amplitudes per axis plus a random straight drift, flatter in z (drawn on a
    table), scaled to span 0.2 m; fixed seed."""
    from skillbank.sim.skills import SKILLS, nominal_path

    paths = {name: nominal_path(name) for name in list(SKILLS)[:n_skills]}
    s = np.linspace(0.0, 1.0, 400)[:, None]
    for j in range(len(paths), n_skills):
        rng = np.random.default_rng([seed, j])
        path = rng.normal(size=3) * s
        for h in range(1, 4):
            path = (
                path
                + (rng.normal(size=3) * np.sin(2 * np.pi * h * s) + rng.normal(size=3) * np.cos(2 * np.pi * h * s)) / h
            )
        path *= [1.0, 1.0, 0.4]
        path -= path[0]
        paths[f"shape_{j:03d}"] = path * 0.2 / np.ptp(path, axis=0).max()
    return paths


def demonstration(path: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One preprocessed demonstration (n, 3) of ``path`` at 100 Hz: turned a few degrees about
    z, scaled by up to 10 %, 4-8 s long at a minimum-jerk pace with a slower or faster
    middle, 0.5 mm of tremor."""
    from skillbank.sim.skills import point_along

    angle, scale = np.deg2rad(rng.uniform(-5, 5)), rng.uniform(0.9, 1.1)
    turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    tau = np.linspace(0.0, 1.0, int(rng.uniform(4, 8) * RATE_HZ))
    pace = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    pace = pace + rng.uniform(-0.05, 0.05) * np.sin(np.pi * pace) ** 2 * np.sin(2 * np.pi * pace)
    return scale * point_along(path, pace) @ turn.T + rng.normal(0, 5e-4, (len(tau), 3))


def synthetic_training_set(n_skills: int, per_template: int = 100):
    """(library, training set) tables as the assets make them: TEMPLATES demonstrations per
    skill through ``build_library`` (length LENGTH, centred), then ``training_table``."""
    import pandas as pd

    from skillbank.learning.augment import AugmentConfig, training_table
    from skillbank.learning.library import LibraryConfig, build_library

    templates, tables = [], {}
    for skill, path in skill_paths(n_skills).items():
        for k in range(TEMPLATES):
            rid = f"{skill}-{k + 1:02d}"
            xyz = demonstration(path, np.random.default_rng([n_skills, len(templates)]))
            tables[rid] = pd.DataFrame(
                {"t": np.arange(len(xyz)) / RATE_HZ, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}
            )
            templates.append({"recording_id": rid, "label": skill, "source": "synthetic", "sha256": rid})
    library = build_library(templates, tables, LibraryConfig(series_length=LENGTH))
    return library, training_table(library, AugmentConfig(per_template=per_template))


def fit_one(n_skills: int, per_template: int = 100) -> dict:
    """Fit the classifier and the novelty detector on the synthetic library of ``n_skills``
    (run in a process of its own: its peak RSS is this fit's)."""
    from skillbank.learning.recognition import RecognitionConfig, fit_classifier, fit_novelty

    t0 = time.perf_counter()
    library, training = synthetic_training_set(n_skills, per_template)
    made_s = time.perf_counter() - t0
    config = RecognitionConfig()
    with PeakRSS() as rss:
        t0 = time.perf_counter()
        clf = fit_classifier(training, config)
        fit_s = time.perf_counter() - t0
        novelty = fit_novelty(clf, training, config, library)
        novelty_s = time.perf_counter() - t0 - fit_s
    return {
        "skills": n_skills,
        "templates": len(library),
        "series": len(training),
        "length": LENGTH,
        "data_s": made_s,
        "fit_s": fit_s + novelty_s,
        "classifier_s": fit_s,
        "novelty_s": novelty_s,
        **{k: v for k, v in clf.timings_.items() if k != "fit_s"},
        "features": int(clf.sfd_.n_active[0]),
        "kept_features": clf.n_kept_,
        "novelty_method": novelty.method,
        "validation_accuracy": float(clf.sfd_.accuracy[clf.sfd_.selected]),
        "novelty_threshold": novelty.threshold_,
        "full_alpha": clf.full_alpha_,
        "alpha": clf.alpha_,
        "rss_before_fit_bytes": rss.start,
        "rss_peak_fit_bytes": rss.peak,
        "max_rss_bytes": max_rss_bytes(),
    }


def fit_in_own_process(n_skills: int, per_template: int) -> dict:
    done = subprocess.run(
        [sys.executable, __file__, "--fit-one", str(n_skills), "--per-template", str(per_template)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"the fit of {n_skills} skills failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


# -- checks, the table, the results file --------------------------------------------------------


def check_registration(home: Home, instance, reg: dict, n: int) -> None:
    """Every file registered exactly once, every tick's partitions in the instance, no run
    requested twice and every recording in exactly one run."""
    from skillbank.recordings.registry import Registry

    entries = Registry(home).load()
    keys = [e["key"] for e in entries.values()]
    assert len(entries) == n and len(set(keys)) == n, (len(entries), len(set(keys)), n)
    assert sorted(reg["added"]) == sorted(keys) and len(set(reg["added"])) == n
    ordered = instance.get_dynamic_partitions("recordings")
    assert ordered == reg["added"], "the instance lacks partitions a tick requested"
    run_keys = [r.run_key for r in reg["requests"]]
    assert len(set(run_keys)) == len(run_keys), "a run was requested twice"
    covered = []
    for r in reg["requests"]:
        first = r.tags.get("dagster/asset_partition_range_start", r.partition_key)
        last = r.tags.get("dagster/asset_partition_range_end", r.partition_key)
        covered += ordered[ordered.index(first) : ordered.index(last) + 1]
    assert sorted(covered) == sorted(ordered), "a recording is in no run, or in two"


def gib(b: float) -> str:
    return f"{b / 2**30:.2f} GiB"


def summarise(reg: dict, proc: dict | None, plain: dict | None, n_bytes: int) -> dict:
    from pipelines.intake import BATCH
    from pipelines.sensors import MAX_BYTES_PER_TICK

    working = [t["seconds"] for t in reg["ticks"] if t["added"]]
    out = {
        "register": {
            "files": len(reg["added"]),
            "bytes": n_bytes,
            "ticks": len(working),
            "ticks_with_nothing_new": len(reg["ticks"]) - len(working),
            "tick_s_median": statistics.median(working),
            "tick_s_max": max(working),
            "total_s": sum(t["seconds"] for t in reg["ticks"]),
            "files_per_s": len(reg["added"]) / sum(working),
            "max_bytes_per_tick": MAX_BYTES_PER_TICK,
            "per_tick": [{k: t[k] for k in ("seconds", "added", "runs")} for t in reg["ticks"]],
        }
    }
    if proc:
        runs = proc["runs"]
        seconds = sum(r["seconds"] for r in runs)
        steps = {}
        for r in runs:
            for k, v in r["steps_s"].items():
                steps[k] = steps.get(k, 0.0) + v
        out["process"] = {
            "recordings": proc["recordings"],
            "batch": BATCH,
            "runs": len(runs),
            "all_succeeded": all(r["success"] for r in runs),
            "total_s": seconds,
            "recordings_per_min": 60 * proc["recordings"] / seconds,
            "seconds_per_recording_by_step": {k: v / proc["recordings"] for k, v in steps.items()},
            "plain_seconds_per_recording": plain,
            "plain_recordings_per_min": 60 / sum(plain.values()),
            "max_rss_bytes": proc["max_rss_bytes"],
            "rss_peak_per_run_bytes": [r["rss_peak_bytes"] for r in runs],
            "rss_start_per_run_bytes": [r["rss_start_bytes"] for r in runs],
            "per_run": runs,
        }
    return out


def print_table(results: dict) -> None:
    r = results["register"]
    print(
        f"\nregister  {r['files']:,} files ({r['bytes'] / 1e9:.1f} GB) in {r['ticks']} ticks (+1 with nothing new): "
        f"{r['tick_s_median']:.1f} s median, {r['tick_s_max']:.1f} s max a tick (Dagster's limit: 60 s), "
        f"{r['total_s']:.1f} s in all, {r['files_per_s']:.0f} files/s"
    )
    if "process" in results:
        p = results["process"]
        peaks = p["rss_peak_per_run_bytes"]
        by_step = ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in p["seconds_per_recording_by_step"].items())
        print(
            f"process   {p['recordings']:,} recordings in {p['runs']} runs of <= {p['batch']}: "
            f"{p['total_s'] / 60:.1f} min, "
            f"{p['recordings_per_min']:.0f} recordings/min ({by_step} a recording)"
        )
        base = p["plain_seconds_per_recording"]
        print(
            f"          baseline, the same work as plain calls: {p['plain_recordings_per_min']:.0f} recordings/min "
            f"({', '.join(f'{k} {1e3 * v:.0f} ms' for k, v in base.items())}): "
            f"Dagster runs take {p['plain_recordings_per_min'] / p['recordings_per_min']:.1f}x as long"
        )
        print(
            f"          peak RSS per run: {', '.join(f'{b / 2**30:.2f}' for b in peaks)} GiB "
            f"(first {gib(peaks[0])}, last {gib(peaks[-1])}; "
            f"high-water mark of the process {gib(p['max_rss_bytes'])})"
        )
    if results.get("train"):
        print(
            f"train     {'skills':>6} {'series':>7} {'fit s':>7} {'transform':>9} {'alpha':>7} {'SFD':>7}"
            f" {'refit':>6} {'LOF':>6}"
            f" {'kept':>5} {'peak RSS (fit)':>15} {'max RSS':>10}"
        )
        for t in results["train"]:
            print(
                f"          {t['skills']:>6} {t['series']:>7,} {t['fit_s']:>7.1f} {t['transform_s']:>9.1f}"
                f" {t['alpha_s']:>7.1f}"
                f" {t['sfd_s']:>7.1f} {t['refit_s']:>6.1f} {t['novelty_s']:>6.1f} {t['kept_features']:>5}"
                f" {gib(t['rss_peak_fit_bytes']):>15} {gib(t['max_rss_bytes']):>10}"
            )
        first = results["train"][0]
        for t in results["train"][1:]:
            print(
                f"          {t['skills']} / {first['skills']} skills: {t['series'] / first['series']:.1f}x the series, "
                f"{t['fit_s'] / first['fit_s']:.1f}x the fit time, "
                f"{t['rss_peak_fit_bytes'] / first['rss_peak_fit_bytes']:.1f}x the memory"
            )


def register_and_process(n_recordings: int, n_process: int) -> dict:
    """``n_recordings`` dropped into the inbox of a new home, registered tick by tick as the
    sensor does, and ``n_process`` of them processed as its runs, beside the same work as
    plain calls; the summary of both."""
    import dagster as dg

    from pipelines.sensors import SETTLE_S

    with tempfile.TemporaryDirectory(prefix="skillbank-load-") as tmp:
        home = Home(Path(tmp) / "home")
        home.root.mkdir()
        os.environ["SKILLBANK_HOME"] = str(home.root)  # the definitions' IO manager and resources find it here
        print(
            f"dropping {n_recordings:,} recordings into {home.inbox} (copies of {SOURCES} simulated ones; not timed)",
            flush=True,
        )
        n_bytes = drop_recordings(home, n_recordings, Path(tmp) / "sources")
        newest = max(p.stat().st_mtime for p in home.inbox.iterdir())
        time.sleep(max(0.0, newest + SETTLE_S + 0.5 - time.time()))  # the sensor leaves files younger than SETTLE_S

        with dg.instance_for_test() as instance:
            reg = register(home, instance)
            check_registration(home, instance, reg, n_recordings)
            for i, t in enumerate(reg["ticks"]):
                print(
                    f"  tick {i + 1}: {t['seconds']:.2f} s, {t['added']} registered, {t['runs']} runs requested"
                    + (f" ({t['skip']})" if "skip" in t else ""),
                    flush=True,
                )
            proc = plain = None
            if n_process:
                print(
                    f"processing {n_process:,} recordings (raw_recording, trajectories, preprocessed) "
                    f"as the sensor's runs",
                    flush=True,
                )
                proc = process(home, instance, reg["requests"], n_process)
                lake = len(recording_tables(home.lake, PREPROCESSED))
                assert lake == proc["recordings"], (lake, proc["recordings"])
                sample = reg["added"][:: max(1, len(reg["added"]) // 40)][:40]
                print(f"baseline: the same work on {len(sample)} of them as plain calls, no Dagster", flush=True)
                plain = plain_work(home, sample, Path(tmp) / "plain")
        return summarise(reg, proc, plain, n_bytes)


def train_each_size(skills: list[int], per_template: int) -> list[dict]:
    """One fit per library size, each in a process of its own."""
    trained: list[dict] = []
    for n_skills in skills:
        print(
            f"training on {n_skills} skills x {TEMPLATES} templates x {per_template} augmentations "
            f"(a process of its own)",
            flush=True,
        )
        trained.append(fit_in_own_process(n_skills, per_template))
        t = trained[-1]
        print(
            f"  {t['series']:,} series: fit {t['fit_s']:.1f} s, peak RSS {gib(t['rss_peak_fit_bytes'])}, "
            f"kept {t['kept_features']} of {t['features']} features, "
            f"validation accuracy {t['validation_accuracy']:.3f}",
            flush=True,
        )
    return trained


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recordings", type=int, default=1000, help="files dropped into the inbox")
    parser.add_argument("--process", type=int, default=None, help="recordings to process (default: all)")
    parser.add_argument("--skills", type=int, nargs="*", default=[11, 30, 100], help="library sizes to train on")
    parser.add_argument("--per-template", type=int, default=100, help="augmentations per template")
    parser.add_argument("--quick", action="store_true", help="100 recordings, 11 skills x 5 x 20: about a minute")
    # the training step, in a process of its own
    parser.add_argument("--fit-one", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.fit_one:
        print(json.dumps(fit_one(args.fit_one, args.per_template)))
        return
    if args.quick:
        args.recordings, args.skills, args.per_template = 100, [11], 20
    n_process = args.recordings if args.process is None else min(args.process, args.recordings)

    results = {"machine": {"cpus": os.cpu_count(), "memory_bytes": os.sysconf("SC_PHYS_PAGES") * PAGE}}
    results.update(register_and_process(args.recordings, n_process))
    results["train"] = train_each_size(args.skills, args.per_template)
    print_table(results)
    if args.quick:
        print("(--quick: not saved)")
        return
    out = Path(__file__).with_name("results")
    out.mkdir(exist_ok=True)
    (out / "load.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
