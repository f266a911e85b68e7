"""The ``skillbank`` command: simulate sessions, run the pipeline, open the UI.

Every subcommand works on SKILLBANK_HOME (default: the repository's datasets/).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from skillbank import __version__
from skillbank.errors import SkillbankError
from skillbank.home import DEFAULT_PLAN, REPO_ROOT, Home
from skillbank.progress import clock


def _print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, default=_plain)
    sys.stdout.write("\n")


def _plain(value):
    """What json cannot write by itself: numpy numbers and arrays as plain numbers and
    lists, anything else (paths, times) as text."""
    import numpy as np

    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    return str(value)


def _number(kind, wanted: str, ok):
    """An argparse type: ``kind(text)`` if ``ok`` of it, else an error saying what is wanted."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not ok(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not {wanted}")
        return value

    return parse


SECONDS = _number(float, "a number of seconds > 0", lambda v: math.isfinite(v) and v > 0)
COUNT = _number(int, "a whole number >= 0", lambda v: v >= 0)
WORKERS = _number(int, "a number of workers >= 1", lambda v: v >= 1)
PORT = _number(int, "a port number (1 .. 65535)", lambda v: 1 <= v <= 65535)


def cmd_simulate(args) -> int:
    from tqdm import tqdm

    from skillbank.sim.plan import expand, load_plan
    from skillbank.sim.session import simulate_plan

    home = Home.from_env()
    plan = load_plan(home.find_plan(args.plan))
    if args.seed is not None:
        plan = plan.model_copy(update={"seed": args.seed})
    specs = expand(plan)
    started = time.perf_counter()
    with tqdm(total=len(specs), desc=f"simulating {plan.name}", unit="rec", disable=args.json or None) as bar:
        results = simulate_plan(specs, home.raw, workers=args.workers, on_done=lambda r: bar.update())
    wall = time.perf_counter() - started
    simulated = [r for r in results if not r.skipped]
    sim_seconds = sum(r.duration_s for r in simulated)
    violations = {r.recording_id: r.joint_limit_violations for r in results if r.joint_limit_violations}
    summary = {
        "plan": plan.name,
        "seed": plan.seed,
        "recordings": len(results),
        "simulated": len(simulated),
        "up_to_date": len(results) - len(simulated),
        "simulated_seconds": round(sim_seconds, 3),
        "wall_seconds": round(wall, 3),
        "joint_limit_violations": violations,
        "folder": str(home.raw / plan.name),
    }
    if args.json:
        _print_json(summary)
    else:
        speed = f", {sim_seconds / wall:.0f}x real time" if simulated else ""
        print(f"{len(results)} recordings of plan {plan.name!r} in {summary['folder']}")
        print(
            f"  simulated {len(simulated)} ({sim_seconds:.1f} s of teaching in {wall:.1f} s{speed}), "
            f"{summary['up_to_date']} already up to date"
        )
        for rid, n in violations.items():
            print(f"  warning: {rid}: {n} samples beyond the FR3 joint limits")
    return 0


def cmd_run(args) -> int:
    from pipelines.app import runner
    from pipelines.environment import prepare_dagster_home

    home = Home.from_env()
    prepare_dagster_home(home)
    # a signal that lands while the instance's pool closes a SQLite connection is logged by
    # the pool with a traceback; the stop says it in a line (the run is marked canceled)
    logging.getLogger("sqlalchemy.pool").setLevel(logging.CRITICAL)
    with runner.SignalStop() as stop:
        try:
            summary = runner.run_all(home, progress=not args.json, stop=stop)
        except KeyboardInterrupt:
            signum = stop.signum or signal.SIGINT
            print(
                f"skillbank run: stopped by {signal.Signals(signum).name}: no further run started, the one it "
                "interrupted (if any) is marked canceled; `skillbank run` again goes on from there",
                file=sys.stderr,
            )
            return 128 + signum
    if args.json:
        _print_json(summary)
    else:
        failed = sum(not r["success"] for r in summary["runs"])
        print(
            f"{summary['recordings']} recordings registered ({summary['new']} new); "
            f"{len(summary['runs'])} runs, {f'{failed} FAILED' if failed else 'all succeeded'}, "
            f"in {clock(summary['seconds'])}"
        )
        if not summary["runs"]:
            print("  nothing new since the last run: nothing to materialise")
        for rel, reason in summary["quarantined"].items():
            print(f"  quarantined {rel}: {reason}")
        for rel in summary["unsettled"]:
            print(f"  left for the next run: {rel} (still being written after {runner.SETTLE_WAIT_MAX_S:g} s)")
        print(f"Parquet lake: {summary['lake']}")
        for name, path in sorted(summary["tables"].items()):  # each one there: made, not only declared
            print(f"  {name}: {path}")
        if home.models.exists():
            print(f"Models: {home.models}")
        print(f"Dagster instance: {os.environ['DAGSTER_HOME']} (open it with `make ui`)")
    return 0 if summary["ok"] else 1


def _sensor_channels(text: str) -> list[str]:
    from skillbank.recordings.tabular import sensor_channels_problem

    names = [name.strip() for name in text.split(",")]
    if problem := sensor_channels_problem(names):
        raise argparse.ArgumentTypeError(problem)
    return names


def _import_conflict(args) -> str | None:
    if args.sensor_channels and args.position_unit != "m":
        return "--position-unit is the unit of positions: sensor channels (--sensor-channels) are imported as they are"
    return None


def cmd_import(args) -> int:
    from skillbank.names import shown
    from skillbank.recordings.tabular import import_tabular

    home = Home.from_env()
    result = import_tabular(
        args.files,
        home.raw,
        role=args.role,
        time_unit=args.time_unit,
        position_unit=args.position_unit,
        sensor_channels=args.sensor_channels,
    )
    if args.json:
        _print_json({"imported": result.imported, "already": result.already, "rejected": result.rejected})
    else:  # names and ids come from the files: shown quoted when not plain text (names.shown)
        for item in result.imported:
            print(
                f"imported {item['file']} [{shown(item['demo_id'])}] {item['skill'] or '(no skill)'}: "
                f"{item['samples']} samples -> {item['path']}"
            )
        for item in result.already:
            print(f"already imported {item['file']} [{shown(item['demo_id'])}] -> {item['path']}")
        for item in result.rejected:
            where = f"{item['file']} [{shown(item['demo_id'])}]" if item["demo_id"] else item["file"]
            print(f"error: {where}: {item['reason']}", file=sys.stderr)
        already = f", {len(result.already)} already imported" if result.already else ""
        print(
            f"{len(result.imported)} demonstrations imported{already}, {len(result.rejected)} refused; "
            "`skillbank run` processes them"
        )
    return 0 if result.imported or result.already or not result.rejected else 1


def _answer_each_demonstration(args, answer, show) -> int:
    """The current model's ``answer(recognizer, t, xyz) -> dict`` for every demonstration in
    ``args.file``: as one JSON list, or a few lines each by ``show(answer)``; a demonstration
    that cannot be answered is an error line, the others go on (none answered: status 2)."""
    from skillbank.learning.recognition import load_recognizer
    from skillbank.names import shown
    from skillbank.recordings.trajectory import read_demonstrations

    home = Home.from_env()
    demos, errors = read_demonstrations(args.file)  # the file first: what is wrong with it is the news
    recognizer = load_recognizer(home.models)
    answers = []
    for demo_id, t, xyz in demos:
        try:
            answers.append({"demo_id": demo_id, **answer(recognizer, t, xyz)})
        except SkillbankError as exc:
            errors.append(f"{args.file} [{shown(demo_id)}]: {exc}")
    for line in errors:
        print(f"skillbank {args.command}: error: {line}", file=sys.stderr)
    if not answers:
        return 2
    if args.json:
        _print_json(answers)
    else:
        for a in answers:
            show(a)
        print(f"(model {recognizer.version} in {home.models})")
    return 0


def cmd_classify(args) -> int:
    def show(a):
        ranked = sorted(a["scores"].items(), key=lambda kv: -kv[1])[:3]
        flag = "NEW (in no skill of the library)" if a["novel"] else "known"
        by = " (named by its templates; the classifier's scores:)" if a.get("named_by") == "template" else ""
        print(
            f"{a['demo_id']}: {a['skill']}{by}  [{', '.join(f'{k} {v:+.2f}' for k, v in ranked)}]  "
            f"novelty {a['novelty_score']:.2f}: {flag}"
        )

    return _answer_each_demonstration(args, lambda recognizer, t, xyz: recognizer.classify(t, xyz).to_dict(), show)


def cmd_execute(args) -> int:
    """Plan a confirmed task program, run it on the simulated FR3 and record it into
    raw/executions/, where the pipeline takes it in like any recording; nothing is written
    when the program cannot be executed (the error names the step)."""
    from skillbank.execution.planner import PlannerConfig
    from skillbank.execution.primitives import library_primitives
    from skillbank.execution.programs import execute_program, execution_path, write_execution
    from skillbank.io import read_table
    from skillbank.lake import RAW_RECORDINGS, SKILL_LIBRARY, TASK_PROGRAMS, table_path
    from skillbank.names import KEY_PATTERN

    home = Home.from_env()
    key = args.recording_id
    if not KEY_PATTERN.match(key):
        raise SkillbankError(
            f"{key!r} is no recording id (letters, digits, '_', '.', '-': as `skillbank review list` shows)"
        )
    program_file = table_path(home.lake, TASK_PROGRAMS, key)
    if not program_file.exists():
        raise SkillbankError(
            f"{key}: no confirmed task program (its segments are confirmed with `skillbank review confirm {key}`, "
            "then `skillbank run` makes the program)"
        )
    library_file = table_path(home.lake, SKILL_LIBRARY)
    if not library_file.exists():
        raise SkillbankError(f"{library_file}: no skill library yet (`skillbank run` makes it)")
    catalogue_file = table_path(home.lake, RAW_RECORDINGS)
    catalogue = read_table(catalogue_file) if catalogue_file.exists() else None
    source = {}
    if catalogue is not None and (catalogue["recording_id"] == key).any():
        source = catalogue[catalogue["recording_id"] == key].iloc[0].to_dict()
    planner = PlannerConfig(time_scale=args.time_scale)
    executed = execute_program(key, read_table(program_file), library_primitives(read_table(library_file)), planner)
    path = write_execution(execution_path(home.raw, key), executed, source, planner)
    shown = path.relative_to(home.root) if path.is_relative_to(home.root) else path
    summary = {**executed.summary(), "path": str(shown)}
    if args.json:
        print(json.dumps(summary))
        return 0
    print(
        f"{key}: executed [{', '.join(summary['skills'])}] in {summary['duration_s']:.1f} s: tracking RMS "
        f"{summary['tracking_rms_mm']:.2f} mm (max {summary['tracking_max_mm']:.2f}), "
        f"{summary['joint_limit_violations']} samples beyond a joint limit, torque margin "
        f"{100 * summary['min_torque_margin']:.0f} % ({summary['samples_at_torque_limit']} samples at a limit)"
    )
    print(f"recorded {summary['path']}: the recordings sensor (or the next `skillbank run`) takes it in")
    return 0


def segment_config(args):
    from skillbank.segmentation.change_points import SegmentConfig

    # Nothing asked for: the model's own segmentation, calibrated from its library (None).
    # PELT cuts by the penalty (its default unless given); with a count, or binseg, there is none.
    # A count asked for is given as asked: same-skill neighbours are merged only when the count is chosen
    if args.method is None and args.penalty is None and args.n_changes is None:
        return None
    method = args.method or "pelt"
    by_penalty = method == "pelt" and args.n_changes is None
    return SegmentConfig(
        method=method,
        n_changes=args.n_changes,
        penalty_s=(SegmentConfig().penalty_s if args.penalty is None else args.penalty) if by_penalty else None,
        merge_same_skill=args.n_changes is None and not args.no_merge,
    )


def _segment_conflict(args) -> str | None:
    if args.method == "binseg" and args.penalty is not None:
        return (
            "--penalty applies to --method pelt only: binseg cuts at a number of change points "
            "(--n-changes, or the elbow's count without it)"
        )
    return None


def cmd_segment(args) -> int:
    config = segment_config(args)

    def answer(recognizer, t, xyz):
        found = recognizer.segment(t, xyz, config)
        return {
            "change_points_s": list(found.change_points_s),
            "segments": [s.to_dict() for s in found.segments],
            "method": found.method,
            "penalty_s": found.penalty_s,
            "n_changes": found.n_changes,
        }

    def show(a):
        cuts = ", ".join(f"{c:.2f} s" for c in a["change_points_s"])
        print(f"{a['demo_id']}: " + (f"change points at {cuts}" if cuts else "no change point") + f" ({a['method']})")
        for s in a["segments"]:
            flag = "NEW" if s["novel"] else "known"
            flag += " (named by its templates)" if s.get("named_by") == "template" else ""
            print(
                f"  {s['start_s']:7.2f} - {s['end_s']:7.2f} s  {s['skill']:16s} "
                f"novelty {s['novelty_score']:.2f}: {flag}"
            )

    return _answer_each_demonstration(args, answer, show)


def cmd_review(args) -> int:
    from skillbank.review.queue import Review, named_reviewer

    if args.action == "serve":
        from pipelines.app.review_app import serve

        print(
            f"review page on http://{args.host}:{args.port} (home {Home.from_env().root}); Ctrl-C stops it", flush=True
        )
        serve(Home.from_env(), args.host, args.port)
        return 0
    review = Review(Home.from_env())
    if args.action in ("gate", "promote"):
        return _gate_action(args, review.home)
    if args.action == "list":
        return _review_list(review, args)
    if args.action == "show":
        return _review_show(review, args)
    reviewer = named_reviewer(args.reviewer)  # none given: a DecisionError, exit 2
    if args.action == "confirm-unflagged":
        return _review_confirm_unflagged(review, reviewer, args)
    shown = args.proposal
    if args.action == "confirm":
        path = review.confirm(args.id, reviewer, shown)
    elif args.action == "move":
        path = review.move(args.id, args.change_points, reviewer, shown)
    elif args.action == "label":
        path = review.label(args.id, args.segment, args.skill, reviewer, shown)
    else:
        path = review.new_skill(args.id, args.segment, args.name, reviewer, shown)
    print(f"decision written to {path}; the annotation sensor (or the next `skillbank run`) takes it in")
    return 0


def _refusal(home: Home) -> str | None:
    from skillbank.review.promotions import refusal_line

    return refusal_line(home.models, home.annotations)


def _gate_action(args, home: Home) -> int:
    """`review gate`: the newest verdict of the promotion gate; `review promote`: a person
    makes a refused candidate current anyway (a decision kept under annotations/promotions/)."""
    from skillbank.review.promotions import promote_anyway, refusal
    from skillbank.review.queue import named_reviewer

    if args.action == "promote":
        path = promote_anyway(home.models, home.annotations, args.version, named_reviewer(args.reviewer), args.reason)
        print(
            f"promotion of {args.version} written to {path}; the next `skillbank run` (or the daemon) makes it current"
        )
        return 0
    verdict = refusal(home.models, home.annotations, None)
    if args.json:
        _print_json({"refused": verdict})
    else:
        print(_refusal(home) or "no re-trained model waits: the newest candidate passed the gate or was promoted")
    return 0


def _review_list(review, args) -> int:
    """The queue, most useful first, each row with why it stands there (``--json``: the numbers too)."""
    from skillbank.review.queue import filter_queue

    queue = filter_queue(review.queue(everything=args.all), args.flagged, args.uncertain, args.kind or "")
    if args.json:
        _print_json(queue)
        return 0
    refused = _refusal(review.home)  # the models in use are not the newest: say so first
    if refused:
        print(f"{refused}\n")
    if not queue:
        print("nothing to review")
    for r in queue:
        skills = " | ".join(r["skills"])
        print(f"{r['recording_id']:40s} {r['status']:13s} {r['confidence'] or '-':10s} {skills}: {r['reason']}")
    return 0


def _review_show(review, args) -> int:
    from skillbank.review.queue import calibration_line

    shown = review.show(args.id)
    if args.json:
        _print_json(shown)
        return 0
    cuts = ", ".join(f"{c:.2f}" for c in shown["change_points_s"]) or "none"
    print(
        f"{shown['recording_id']} ({shown['status']}), proposal {shown['proposal_id']}, model {shown['model_version']}"
    )
    print(f"  {shown['start_s']:.2f} .. {shown['end_s']:.2f} s, change points at: {cuts}")
    print(f"  model: {calibration_line(shown['model'])}")
    cut = shown["unsure_below"]
    print(f"  unsure: a margin between the two best skills below {cut['value']:.2f} ({cut['source']})")
    for s in shown["segments"]:
        print(f"  #{s['segment']} {s['start_s']:7.2f} - {s['end_s']:7.2f} s  {s['skill']:16s} {s['confidence_text']}")
    print(f"  figure: {shown['figure'] or '(none)'}")
    print(f"  library: {', '.join(shown['library'])}")
    return 0


def _review_confirm_unflagged(review, reviewer: str, args) -> int:
    """Every unflagged single skill confirmed, each on its own: how many, and which were refused and why."""
    answer = review.confirm_unflagged(reviewer)
    if args.json:
        _print_json(answer)
    else:
        print(f"confirmed {len(answer['confirmed'])} single-skill recording(s) as {reviewer}")
        for r in answer["refused"]:
            print(f"refused {r['recording_id']}: {r['reason']}")
        if answer["confirmed"]:
            print("the annotation sensor (or the next `skillbank run`) takes the decisions in")
    return 1 if answer["refused"] else 0


def _ui_conflict(args) -> str | None:
    if args.port == args.review_port:
        return (
            f"--review-port must differ from --port (both {args.port}): "
            "the review page and the Dagster UI each need their own"
        )
    return None


def cmd_figures(args) -> int:
    """The headline figures of the last run's reports, dev and held-out with their 95 %
    intervals, every segmentation method side by side and the foreign libraries: the
    Markdown tables the docs quote. ``--save`` copies what the docs quote from the home
    (reports, the step times of its Dagster runs) into a snapshot folder; ``--docs``
    rewrites every generated block of README.md and docs/*.md from a snapshot."""
    from skillbank.evaluation.headline import foreign_markdown, headline_markdown, segmentation_methods_markdown
    from skillbank.io import read_table
    from skillbank.lake import FOREIGN_LIBRARY, HEADLINE, SEGMENT_CLASSIFICATION, SEGMENTATION_ACCURACY, table_path

    if args.save:
        print(f"snapshot of {Home.from_env().root} saved in {_save_snapshot(Home.from_env(), Path(args.save))}")
    if args.docs:
        for path in _rewrite_docs(Path(args.docs)):
            print(f"rewrote the generated blocks of {path}")
    if args.save or args.docs:
        return 0
    lake = Home.from_env().lake
    report = table_path(lake, HEADLINE)
    if not report.exists():
        raise SkillbankError(f"{report}: no headline report yet (run `skillbank run` first)")
    print(headline_markdown(read_table(report)))
    accuracy, segments = table_path(lake, SEGMENTATION_ACCURACY), table_path(lake, SEGMENT_CLASSIFICATION)
    if accuracy.exists() and segments.exists():
        print()
        print(segmentation_methods_markdown(read_table(accuracy), read_table(segments)))
    foreign = table_path(lake, FOREIGN_LIBRARY)
    if foreign.exists():
        print()
        print(foreign_markdown(read_table(foreign)))
    return 0


DOCS_SNAPSHOT = REPO_ROOT / "docs" / "results"


def _runs_of_last_skillbank_run(home: Home):
    """(runs, steps): the Dagster runs of the home's latest `skillbank run` (every run when
    none was launched by it) with their wall times, and their step times summed per step."""
    import dagster as dg
    import pandas as pd

    from pipelines.app.runner import LAUNCHED_BY
    from pipelines.environment import prepare_dagster_home

    prepare_dagster_home(home)
    instance = dg.DagsterInstance.get()
    runs = instance.get_runs()  # newest first
    ours = [r for r in runs if all(r.tags.get(k) == v for k, v in LAUNCHED_BY.items())]
    if ours:
        runs = [r for r in ours if r.tags.get("skillbank/pid") == ours[0].tags.get("skillbank/pid")]
    rows: list[dict[str, Any]] = []
    times: list[dict[str, Any]] = []
    for run in reversed(runs):
        stats = instance.get_run_stats(run.run_id)
        if stats.start_time is None or stats.end_time is None:
            continue
        first, last = (
            run.tags.get("dagster/asset_partition_range_start"),
            run.tags.get("dagster/asset_partition_range_end"),
        )
        what = f"{len(run.asset_selection or [])} assets" + (f" of {first} .. {last}" if first else "")
        rows.append(
            {
                "run_id": run.run_id,
                "what": what,
                "start": stats.start_time,
                "seconds": stats.end_time - stats.start_time,
                "status": run.status.value,
            }
        )
        for step in instance.get_run_step_stats(run.run_id):
            if step.start_time is not None and step.end_time is not None:
                times.append({"step": step.step_key, "seconds": step.end_time - step.start_time})
    if not rows:
        raise SkillbankError(f"{home.dagster_home}: no finished Dagster run (run `skillbank run` first)")
    made = min(r["start"] for r in rows)
    runs = pd.DataFrame([{**r, "start": round(r["start"] - made, 3), "seconds": round(r["seconds"], 3)} for r in rows])
    runs = runs.rename(columns={"start": "start_s"})
    steps = pd.DataFrame(times).groupby("step", sort=False)["seconds"].agg(runs="count", seconds="sum").reset_index()
    steps["seconds"] = steps["seconds"].round(3)
    return runs, steps, made


def _save_snapshot(home: Home, folder: Path) -> Path:
    """Copy what the docs quote from ``home`` into ``folder``: the reports' columns the
    renderers read (skillbank.evaluation.headline.SNAPSHOT_TABLES) as CSV, the runs and step times of
    its latest `skillbank run`, and run.json (commit, dates, plans, recordings)."""
    import datetime as dt
    import subprocess

    from skillbank.evaluation.headline import RUN_FILE, RUNS_FILE, SNAPSHOT_TABLES, STEPS_FILE
    from skillbank.io import read_table
    from skillbank.lake import RAW_RECORDINGS, table_path

    missing = [table for table, _ in SNAPSHOT_TABLES.values() if not table_path(home.lake, table).exists()]
    if missing:
        raise SkillbankError(f"{home.lake}: no {', '.join(missing)} yet (run `skillbank run` first)")
    folder.mkdir(parents=True, exist_ok=True)
    for name, (table, columns) in SNAPSHOT_TABLES.items():
        read_table(table_path(home.lake, table))[columns].to_csv(folder / name, index=False)
    runs, steps, made = _runs_of_last_skillbank_run(home)
    runs.to_csv(folder / RUNS_FILE, index=False)
    steps.to_csv(folder / STEPS_FILE, index=False)
    catalogue = read_table(table_path(home.lake, RAW_RECORDINGS))
    written = [p.stat().st_mtime for p in home.raw.rglob("*") if p.is_file()]

    def git(*command):
        return subprocess.run(["git", *command], cwd=REPO_ROOT, capture_output=True, text=True).stdout.strip()

    when = lambda t: dt.datetime.fromtimestamp(t, dt.UTC).isoformat(timespec="seconds")  # noqa: E731
    # the home's code: the newest commit of HEAD's history older than its first run (right for a
    # run on a clean checkout that HEAD has only moved on from since), and what differs from it now
    code = ("skillbank", "assets", "pipelines", "datasets/plans")
    commit = git("rev-list", "-1", f"--before={int(made)}", "HEAD") or git("rev-parse", "HEAD") or "unknown"
    run = {
        "commit": commit,
        "saved_at_commit": git("rev-parse", "HEAD") or "unknown",
        "code_changed_since": git("diff", "--name-only", commit, "--", *code).split(),
        "made": when(made),
        "saved": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "plans": sorted(p for p in catalogue["plan"].unique() if p),
        "recordings": len(catalogue),
        "simulate_s": round(max(written) - min(written), 1) if written else 0.0,
        "cpus": os.cpu_count(),
    }
    (folder / RUN_FILE).write_text(json.dumps(run, indent=2) + "\n")
    return folder


def _rewrite_docs(snapshot: Path) -> list[Path]:
    """Rewrite the generated blocks of README.md and docs/*.md from ``snapshot`` (figures,
    benchmark output) and from the code (the assets' run configs and columns); the files changed."""
    from assets.params import PARAMETERS_BLOCK, parameter_blocks
    from assets.schema import COLUMNS_BLOCK, column_blocks
    from skillbank.evaluation.headline import (
        BENCHMARK_BLOCK,
        FIGURES_BLOCK,
        RUN_FILE,
        benchmark_blocks,
        render_blocks,
        rewrite_blocks,
    )

    if not (snapshot / RUN_FILE).exists():
        raise SkillbankError(f"{snapshot}: no snapshot (make one with `skillbank figures --save {snapshot}`)")
    figures, bench = render_blocks(snapshot), benchmark_blocks(snapshot)
    changed = []
    for path in [REPO_ROOT / "README.md", *sorted((REPO_ROOT / "docs").glob("*.md"))]:
        text = path.read_text()
        new, unknown = rewrite_blocks(text, FIGURES_BLOCK, figures)
        new, no_output = rewrite_blocks(new, BENCHMARK_BLOCK, bench)
        new, no_config = rewrite_blocks(new, PARAMETERS_BLOCK, parameter_blocks())
        new, no_table = rewrite_blocks(new, COLUMNS_BLOCK, column_blocks())
        if unknown or no_output:
            raise SkillbankError(f"{path}: no figures named {', '.join(unknown + no_output)} in {snapshot}")
        if no_config:
            raise SkillbankError(f"{path}: no asset with a run config named {', '.join(no_config)}")
        if no_table:
            raise SkillbankError(f"{path}: no lake table named {', '.join(no_table)}")
        if new != text:
            path.write_text(new)
            changed.append(path)
    return changed


# dagster dev gives its webserver and its daemon 60 s each to stop before it kills them
UI_SHUTDOWN_S = 150


def cmd_ui(args) -> int:
    """`dagster dev` on this home's instance, and the review page beside it."""
    import subprocess

    from pipelines.environment import prepare_dagster_home

    home = Home.from_env()
    prepare_dagster_home(home)
    # the partitions link to the review page and the page back to them where this serves them
    for variable, value in ui_links(args.host, args.port, args.review_port).items():
        os.environ.setdefault(variable, value)  # unless the operator set them (a proxy, another name)

    def start(*argv: str) -> subprocess.Popen:
        # Its own process group, so one Ctrl-C reaches it once, from here (a second SIGINT
        # would cut dagster dev's own shutdown of its webserver and daemon short); SIGINT
        # restored, since a child of a script starts with it ignored.
        return subprocess.Popen(
            [sys.executable, "-m", *argv],
            cwd=REPO_ROOT,
            process_group=0,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )

    page = start("pipelines.app.cli", "review", "serve", "--host", args.host, "--port", str(args.review_port))
    print(
        f"Dagster UI on http://{args.host}:{args.port} (instance {os.environ['DAGSTER_HOME']}); "
        f"review page on http://{args.host}:{args.review_port}",
        flush=True,
    )
    dev = start("dagster", "dev", "-w", str(REPO_ROOT / "workspace.yaml"), "-h", args.host, "-p", str(args.port))
    interrupted: list[int] = []

    def stop_children() -> None:
        for child in (dev, page):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(child.pid, signal.SIGINT)

    def on_signal(signum, frame) -> None:
        if not interrupted:  # once: dagster dev then stops its webserver, daemon and runs itself
            interrupted.append(signum)
            stop_children()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        code = dev.wait()
    finally:
        if not interrupted:  # dagster dev ended by itself: the page goes with it
            stop_children()
        for name, child in (("the review page", page), ("dagster dev", dev)):
            try:
                child.wait(timeout=UI_SHUTDOWN_S)
            except subprocess.TimeoutExpired:
                print(f"{name} did not stop within {UI_SHUTDOWN_S} s: killed", file=sys.stderr)
                os.killpg(child.pid, signal.SIGKILL)
                child.wait()
    return 130 if interrupted else code


def ui_links(host: str, port: int, review_port: int) -> dict[str, str]:
    """SKILLBANK_DAGSTER_URL and SKILLBANK_REVIEW_URL for `skillbank ui` bound to ``host``
    (skillbank.review.links); a page bound to every address is linked on localhost."""
    from skillbank.review.links import DAGSTER_URL_VARIABLE, REVIEW_URL_VARIABLE

    name = "127.0.0.1" if host in ("", "0.0.0.0", "::") else host
    name = f"[{name.strip('[]')}]" if ":" in name else name  # an IPv6 address in a URL
    return {DAGSTER_URL_VARIABLE: f"http://{name}:{port}", REVIEW_URL_VARIABLE: f"http://{name}:{review_port}"}


def build_parser() -> argparse.ArgumentParser:
    """The command line: one function below per sub-command, in the order ``--help`` lists them."""
    parser = argparse.ArgumentParser(
        prog="skillbank",
        description="Learning from Demonstration on a Franka Research 3: simulate teaching "
        "sessions, turn recordings into Parquet and models, review the results. "
        "Data lives under SKILLBANK_HOME (default: the repository's datasets/).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_simulate(sub)
    _add_run(sub)
    _add_import(sub)
    _add_classify(sub)
    _add_segment(sub)
    _add_execute(sub)
    _add_review(sub)
    _add_figures(sub)
    _add_ui(sub)
    return parser


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate a session plan into SKILLBANK_HOME/raw/<plan>/")
    p.add_argument(
        "--plan", default=DEFAULT_PLAN, help="plan name (in plans/) or path to a plan YAML (default: %(default)s)"
    )
    p.add_argument("--seed", type=COUNT, help="override the plan's seed (>= 0)")
    p.add_argument("--workers", type=WORKERS, help="worker processes (default: one per core)")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary")
    p.set_defaults(func=cmd_simulate)


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="register every recording under SKILLBANK_HOME and materialise all assets")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary")
    p.set_defaults(func=cmd_run)


def _add_import(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="import tabular demonstrations (Parquet or CSV) as recordings of their own")
    p.add_argument(
        "files", nargs="+", type=Path, help="Parquet or CSV files: columns demo_id, skill, t, x, y[, z], extra channels"
    )
    p.add_argument(
        "--role",
        choices=["library", "demo"],
        default="demo",
        help="library: templates of the skill library (default: %(default)s)",
    )
    p.add_argument(
        "--time-unit",
        choices=["s", "ms", "us", "ns", "timestamp"],
        default="s",
        help="unit of column t; timestamp: date-times or durations, counted from the first (default: %(default)s)",
    )
    p.add_argument(
        "--position-unit", choices=["m", "mm"], default="m", help="unit of columns x, y, z (default: %(default)s)"
    )
    p.add_argument(
        "--sensor-channels",
        type=_sensor_channels,
        metavar="NAME,NAME,...",
        help="the channels are these columns and they are not positions (accelerations, angular rates, forces): "
        "x, y are not required, no position unit is checked, idle ends are not trimmed by speed, and the rate is "
        "never interpolated up "
        "(default: columns x, y[, z] are positions in the base frame)",
    )
    p.add_argument("--json", action="store_true", help="print what was imported, already there and refused as JSON")
    p.set_defaults(func=cmd_import, conflict=(p, _import_conflict))


def _add_classify(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("classify", help="recognise the skill of each demonstration in a file, and flag new ones")
    p.add_argument("file", type=Path, help="an MCAP recording, or a tabular file (Parquet or CSV, one or more demo_id)")
    p.add_argument("--json", action="store_true", help="one JSON list: demo_id, skill, scores, novelty_score, novel")
    p.set_defaults(func=cmd_classify)


def _add_execute(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "execute", help="run a confirmed task program on the simulated FR3 and record it into raw/executions/"
    )
    p.add_argument("recording_id", help="the task demonstration whose confirmed program is run")
    p.add_argument(
        "--time-scale",
        type=_number(float, "a factor > 0", lambda v: math.isfinite(v) and v > 0),
        default=1.0,
        help="every step's duration times this (above 1: slower than demonstrated; default 1)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object: the skills, tracking, limits, the file")
    p.set_defaults(func=cmd_execute)


def _add_segment(sub: argparse._SubParsersAction) -> None:
    from skillbank.segmentation.change_points import SegmentConfig

    p = sub.add_parser("segment", help="cut each demonstration in a file into skills and recognise every segment")
    p.add_argument("file", type=Path, help="an MCAP recording, or a tabular file (Parquet or CSV, one or more demo_id)")
    p.add_argument(
        "--method",
        choices=["pelt", "binseg"],
        help="pelt: by a penalty; binseg: binary segmentation by a number of change points "
        "(default: the model's segmentation, calibrated from its library)",
    )
    count = p.add_mutually_exclusive_group()
    count.add_argument(
        "--penalty",
        type=SECONDS,  # None when not given: only --method pelt takes one
        help="PELT penalty in seconds (any rate; the thesis' 140 at 100 Hz is 1.4) "
        f"(default: {SegmentConfig().penalty_s:g})",
    )
    count.add_argument(
        "--n-changes",
        type=COUNT,
        help="exactly this many change points (default for binseg: chosen by the elbow of the cost)",
    )
    p.add_argument(
        "--no-merge", action="store_true", help="keep neighbouring segments the classifier names alike apart"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="one JSON list: demo_id, change_points_s, segments (start_s, end_s, skill, novelty_score, novel)",
    )
    p.set_defaults(func=cmd_segment, conflict=(p, _segment_conflict))


def _add_review(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "review",
        help="review proposals: list, show, decide (confirm, confirm-unflagged, move, label, new-skill); the gate",
    )
    actions = p.add_subparsers(dest="action", required=True)
    a = actions.add_parser(
        "list", help="recordings waiting for review, the most useful answer first (each with the reason)"
    )
    a.add_argument("--all", action="store_true", help="the reviewed ones too")
    a.add_argument("--flagged", action="store_true", help="only those with a segment that looks new")
    a.add_argument("--uncertain", action="store_true", help="only those with a segment the model is unsure of")
    a.add_argument("--kind", choices=["task", "skill"], help="only task demonstrations, or only single skills")
    a.add_argument("--json", action="store_true", help="one JSON list: each row with its reason, margin and scores")
    a = actions.add_parser("serve", help="the review page for operators, in a browser")
    a.add_argument("--host", default="127.0.0.1", help="address to bind (default: localhost only)")
    a.add_argument("--port", type=PORT, default=8080)
    a = actions.add_parser(
        "show", help="one recording's proposal: segments, skills, how sure, figure, what the model was calibrated to"
    )
    a.add_argument("id", help="recording id (see `review list`)")
    a.add_argument("--json", action="store_true")
    a = actions.add_parser(
        "gate", help="whether the newest re-trained model was refused by the promotion gate, and why"
    )
    a.add_argument("--json", action="store_true")
    a = actions.add_parser("promote", help="make a model the promotion gate refused current anyway (recorded)")
    a.add_argument("version", help="the refused model's version (`review gate` prints it)")
    a.add_argument("--reviewer", help=REVIEWER_HELP)
    a.add_argument("--reason", default="", help="why, kept with the decision")
    _add_decision_commands(actions)
    p.set_defaults(func=cmd_review)


REVIEWER_HELP = "who decides (required, else $SKILLBANK_REVIEWER; the login name is never taken)"


def _add_decision_commands(actions: argparse._SubParsersAction) -> None:
    for name, text in (
        ("confirm", "accept the proposal as it is (with the changes already decided on it)"),
        ("move", "set the change points"),
        ("label", "name a segment as another library skill"),
        ("new-skill", "declare a segment a new skill: it becomes its template"),
    ):
        a = actions.add_parser(name, help=text)
        a.add_argument("id", help="recording id")
        if name == "move":
            a.add_argument(
                "--change-points",
                type=float,
                nargs="*",
                required=True,
                metavar="S",
                help="change points in s on the recording's clock, as `review show` prints them (none: one skill)",
            )
        if name in ("label", "new-skill"):
            a.add_argument("segment", type=int, help="segment number (#0, #1, ... in `review show`)")
            a.add_argument(
                "skill" if name == "label" else "name",
                help="a library skill" if name == "label" else "the new skill's name (lower case, digits, _)",
            )
        a.add_argument("--reviewer", help=REVIEWER_HELP)
        a.add_argument(
            "--proposal", help="the proposal id `review show` printed: refused if it has been recomputed since"
        )
    a = actions.add_parser(
        "confirm-unflagged",
        help="confirm every waiting single skill proposed as one segment with nothing flagged new, "
        "each as its own decision; exit 1 if any was refused (each named with the reason)",
    )
    a.add_argument("--reviewer", help=REVIEWER_HELP)
    a.add_argument("--json", action="store_true", help="reviewer, confirmed (recording_id, written), refused (reason)")


def _add_figures(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "figures", help="the headline figures of the reports (dev and held-out, 95 %% intervals) as Markdown"
    )
    p.add_argument(
        "--save",
        nargs="?",
        const=str(DOCS_SNAPSHOT),
        metavar="DIR",
        help="copy what the docs quote from the home's reports and Dagster runs into DIR (default: docs/results/)",
    )
    p.add_argument(
        "--docs",
        nargs="?",
        const=str(DOCS_SNAPSHOT),
        metavar="DIR",
        help="rewrite the generated blocks of README.md and docs/*.md from the snapshot in DIR "
        "(default: docs/results/)",
    )
    p.set_defaults(func=cmd_figures)


def _add_ui(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ui", help="the Dagster UI (dagster dev) on this home's instance")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: localhost only)")
    p.add_argument("--port", type=PORT, default=3000)
    p.add_argument("--review-port", type=PORT, default=8080, help="port of the review page (default: %(default)s)")
    p.set_defaults(func=cmd_ui, conflict=(p, _ui_conflict))


def main(argv: list[str] | None = None) -> int:
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `skillbank review list | head` ends quietly
    parser = build_parser()
    args = parser.parse_args(argv)
    # options argparse takes one by one but not together: refused by the command's parser
    command_parser, conflict = getattr(args, "conflict", (parser, lambda args: None))
    problem = conflict(args)
    if problem:
        command_parser.error(problem)
    try:
        return args.func(args)
    except SkillbankError as exc:  # bad input, named by the message; anything else is a bug, shown whole
        print(f"skillbank {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # about a path given or the home (missing, not a folder, no permission)
        if exc.filename is None:  # no path to blame: shown whole
            raise
        print(f"skillbank {args.command}: error: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return 2


def entry() -> None:
    """The `skillbank` command: ``main()``, then out without tearing the interpreter down.
    Native thread pools (Arrow's, started by pandas' Parquet reads) can abort a process while
    Python finalises it ("terminate called without an active exception", SIGABRT after the
    work is done and printed; apache/arrow#34314): a command that has closed what it opened
    and flushed its output has nothing left to tear down."""
    code = main()
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
