"""The `skillbank` command in careless and hostile hands: a bad file or a bad option is one
line and status 2, never a traceback; JSON holds plain numbers; a signal stops `skillbank
run` at once; files still being copied in are waited for, never taken half written."""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import weakref
from pathlib import Path

import dagster as dg
import numpy as np
import pandas as pd
import pytest

from pipelines.app import cli, runner
from skillbank.home import REPO_ROOT

SKILLBANK = str(Path(sys.executable).parent / "skillbank")


def one_error_line(capsys, command: str) -> str:
    """The whole of stderr, which must be one line ``skillbank <command>: error: ...``."""
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"skillbank {command}: error: "), lines
    return lines[0]


@pytest.fixture(scope="module")
def models(small_session, tmp_path_factory):
    """A small model of the small session's library, fitted here: the pipeline takes minutes."""
    from skillbank.learning.augment import AugmentConfig, training_table
    from skillbank.learning.library import LibraryConfig, build_library
    from skillbank.learning.preprocess import PreprocessConfig, preprocess
    from skillbank.learning.recognition import (
        RecognitionConfig,
        fit_classifier,
        fit_novelty,
        model_version,
        save_classifier,
        save_novelty,
    )
    from skillbank.recordings.bag import read_recording

    _, specs, results = small_session
    templates, preprocessed = [], {}
    for spec, result in zip(specs, results):
        if spec.role == "library":
            state = read_recording(result.path).state
            grid, series = preprocess(state.t, state.tcp_position)
            preprocessed[spec.recording_id] = pd.DataFrame(
                {"t": grid, "x": series[:, 0], "y": series[:, 1], "z": series[:, 2]}
            )
            templates.append(
                {"recording_id": spec.recording_id, "label": spec.label, "source": "test", "sha256": spec.recording_id}
            )
    library = build_library(templates, preprocessed, LibraryConfig())
    training = training_table(library, AugmentConfig(per_template=10))
    config = RecognitionConfig(num_kernels=500)
    clf = fit_classifier(training, config)
    version = model_version(training, config, PreprocessConfig())
    folder = tmp_path_factory.mktemp("models")
    save_classifier(
        folder,
        version,
        clf,
        config,
        {"length": int(library["length"].iloc[0]), "alignment": "centre"},
        PreprocessConfig(),
    )
    save_novelty(folder, version, fit_novelty(clf, training, config, library))
    return folder


def a_recording(small_session) -> Path:
    _, _, results = small_session
    return results[0].path


def _trajectory(path: Path):
    """(t, positions) of a recording, every 10th sample: a demonstration for a table."""
    from skillbank.recordings.bag import read_recording

    state = read_recording(path).state
    return state.t[::10], state.tcp_position[::10]


# --- 1. a bad FILE, or no model: one line, status 2 ----------------------------------------


def _bad_files(folder: Path, good: Path) -> dict[str, tuple[Path, str]]:
    """name -> (file, what the message must say)."""
    (folder / "a folder.mcap").mkdir()
    (folder / "notes.txt").write_text("demo_id,t,x,y\n")
    (folder / "empty.mcap").write_bytes(b"")
    (folder / "empty.csv").write_bytes(b"")
    (folder / "noise.mcap").write_bytes(np.random.default_rng(0).bytes(300))
    (folder / "noise.parquet").write_bytes(np.random.default_rng(1).bytes(300))
    (folder / "cut.mcap").write_bytes(good.read_bytes()[:5000])
    (folder / "latin1.csv").write_bytes("demo_id,t,x,y\ncaf\xe9,0,0,0\n".encode("latin-1"))
    (folder / "columns.csv").write_text("a,b\n1,2\n")
    os.mkfifo(folder / "pipe.mcap")  # opened, it would wait for a writer for ever
    return {
        "missing": (folder / "absent.mcap", "no such file"),
        "folder": (folder / "a folder.mcap", "folder"),
        "fifo": (folder / "pipe.mcap", "not a regular file"),
        "txt": (folder / "notes.txt", ".mcap, .parquet or .csv"),
        "empty mcap": (folder / "empty.mcap", "empty"),
        "empty csv": (folder / "empty.csv", "empty"),
        "corrupt mcap": (folder / "noise.mcap", "MCAP"),
        "corrupt parquet": (folder / "noise.parquet", "Parquet"),
        "truncated mcap": (folder / "cut.mcap", "current_pose"),
        "not utf-8": (folder / "latin1.csv", "UTF-8"),
        "no columns": (folder / "columns.csv", "missing columns: demo_id, t, x, y"),
    }


@pytest.mark.parametrize("command", ["classify", "segment"])
def test_a_bad_file_is_one_line_naming_it(home, tmp_path, small_session, capsys, command):
    for name, (path, says) in _bad_files(tmp_path, a_recording(small_session)).items():
        assert cli.main([command, str(path)]) == 2, name
        line = one_error_line(capsys, command)
        assert line.startswith(f"skillbank {command}: error: {path}: ") and says in line, (name, line)


def test_an_unreadable_file_is_one_line(home, tmp_path, small_session, capsys, monkeypatch):
    locked = tmp_path / "locked.mcap"
    shutil.copy(a_recording(small_session), locked)
    locked.chmod(0)
    if os.geteuid() == 0:  # root reads every file: the permission the kernel would refuse anyone else is refused here
        real = os.access
        monkeypatch.setattr(
            os, "access", lambda path, mode, **kw: False if Path(path) == locked else real(path, mode, **kw)
        )
    assert cli.main(["classify", str(locked)]) == 2
    assert "not readable" in one_error_line(capsys, "classify")


def test_no_model_yet_is_one_line(home, small_session, capsys):
    assert cli.main(["classify", str(a_recording(small_session))]) == 2
    assert "train one first (`skillbank run`)" in one_error_line(capsys, "classify")


@pytest.mark.parametrize("pointer", [b"{not json", b"[]", b'{"no": "version"}', b'{"version": 3}', b"\xff"])
def test_a_damaged_model_pointer_is_one_line(home, small_session, capsys, pointer):
    current = home.models / "skill_classifier" / "current.json"
    current.parent.mkdir(parents=True)
    current.write_bytes(pointer)
    assert cli.main(["classify", str(a_recording(small_session))]) == 2
    assert f"{current}: damaged pointer to the current skill_classifier" in one_error_line(capsys, "classify")


def test_a_home_that_is_a_file_is_one_line(tmp_path, monkeypatch, capsys):
    not_a_folder = tmp_path / "home"
    not_a_folder.write_text("")
    monkeypatch.setenv("SKILLBANK_HOME", str(not_a_folder))
    monkeypatch.setenv("DAGSTER_HOME", str(tmp_path))  # prepare_dagster_home sets it; restored after the test
    assert cli.main(["run"]) == 2
    assert "Not a directory" in one_error_line(capsys, "run")


def test_a_table_with_a_bad_demonstration_answers_the_good_ones(home, tmp_path, small_session, models, capsys):
    shutil.copytree(models, home.models)
    state_t, xyz = _trajectory(a_recording(small_session))
    good = pd.DataFrame({"demo_id": "good", "t": state_t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})
    table = tmp_path / "demos.csv"
    pd.concat([good, good.head(3).assign(demo_id="short")]).to_csv(table, index=False)
    assert cli.main(["classify", str(table), "--json"]) == 0
    captured = capsys.readouterr()
    (answer,) = json.loads(captured.out)
    assert answer["demo_id"] == "good" and isinstance(answer["novelty_score"], float)
    (line,) = captured.err.strip().splitlines()
    assert line.startswith(f"skillbank classify: error: {table} [short]: 3 samples"), line

    table.write_text(good.head(3).assign(demo_id="short").to_csv(index=False))
    assert cli.main(["segment", str(table)]) == 2  # nothing answered: a user error like any other
    assert "[short]" in one_error_line(capsys, "segment")


# --- 2. options that do not apply together are refused ------------------------------------


@pytest.mark.parametrize(
    "argv, says",
    [
        (["segment", "f.mcap", "--method", "binseg", "--penalty", "3"], "--penalty applies to --method pelt"),
        (["segment", "f.mcap", "--penalty", "-1"], "--penalty"),
        (["segment", "f.mcap", "--penalty", "nan"], "--penalty"),
        (["segment", "f.mcap", "--n-changes", "-1"], "--n-changes"),
        (["simulate", "--seed", "-1"], "--seed"),
        (["simulate", "--workers", "0"], "--workers"),
        (["ui", "--port", "70000"], "--port"),
        (["ui", "--port", "3000", "--review-port", "3000"], "--review-port"),
        (["review", "serve", "--port", "0"], "--port"),
    ],
)
def test_options_that_do_not_apply_are_refused(home, monkeypatch, capsys, argv, says):
    for name in ("cmd_segment", "cmd_simulate", "cmd_ui", "cmd_review"):  # nothing may start
        monkeypatch.setattr(cli, name, lambda args: pytest.fail(f"{argv} was not refused"))
    with pytest.raises(SystemExit) as stop:
        cli.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert says in err.strip().splitlines()[-1], err


def test_pelt_still_has_its_default_penalty(home):
    assert (
        cli.segment_config(cli.build_parser().parse_args(["segment", "f.mcap"])) is None
    )  # the model's calibrated one
    args = cli.build_parser().parse_args(["segment", "f.mcap", "--method", "pelt"])
    from skillbank.segmentation.change_points import SegmentConfig

    assert cli.segment_config(args).penalty_s == SegmentConfig().penalty_s  # written once, on the dataclass
    assert (
        cli.segment_config(cli.build_parser().parse_args(["segment", "f.mcap", "--method", "binseg"])).penalty_s is None
    )


# --- 3. --version -------------------------------------------------------------------------


def test_version(capsys):
    import skillbank

    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"skillbank {skillbank.__version__}"


# --- 4. plain numbers ---------------------------------------------------------------------


def test_json_holds_plain_numbers(capsys):
    cli._print_json(
        {
            "float": np.float64(30.0),
            "float32": np.float32(0.5),
            "int": np.int64(3),
            "flag": np.bool_(True),
            "list": [np.float64(30.0)],
            "array": np.array([1.5, 2.0]),
            "path": Path("/a"),
        }
    )
    out = capsys.readouterr().out
    assert "np." not in out
    assert json.loads(out) == {
        "float": 30.0,
        "float32": 0.5,
        "int": 3,
        "flag": True,
        "list": [30.0],
        "array": [1.5, 2.0],
        "path": "/a",
    }


# --- 5. SIGTERM stops `skillbank run` as Ctrl-C does --------------------------------------


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_skillbank_run(small_session, home, signum):
    shutil.copytree(small_session[0].raw, home.raw)  # copy2 keeps the times: settled
    proc = subprocess.Popen([SKILLBANK, "run"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        instance, started = None, []
        while not started and time.monotonic() < deadline and proc.poll() is None:
            if instance is None and (home.dagster_home / "dagster.yaml").exists():
                instance = dg.DagsterInstance.from_config(str(home.dagster_home))
            if instance is not None:
                started = instance.get_runs(filters=dg.RunsFilter(statuses=[dg.DagsterRunStatus.STARTED]))
            time.sleep(0.2)
        assert started and proc.poll() is None, proc.communicate()
        proc.send_signal(signum)
        at_signal = {r.run_id for r in instance.get_runs()}
        try:
            out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail(f"`skillbank run` went on after {signum.name}")
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 128 + signum, err
    assert err.strip().splitlines()[-1].startswith(f"skillbank run: stopped by {signum.name}"), err
    assert "Traceback" not in err
    assert {r.run_id for r in instance.get_runs()} == at_signal  # no run started after the signal
    interrupted = instance.get_run_by_id(started[0].run_id)
    assert interrupted.status in (dg.DagsterRunStatus.FAILURE, dg.DagsterRunStatus.CANCELED)
    instance.dispose()


def processes_of(home) -> list[int]:
    """Processes still running with this home in their environment (a step's own process)."""
    mine = f"SKILLBANK_HOME={home.root}".encode()
    found = []
    for proc in Path("/proc").iterdir():
        try:
            if proc.name.isdigit() and mine in (proc / "environ").read_bytes().split(b"\0"):
                found.append(int(proc.name))
        except OSError:  # gone, or not ours to read
            continue
    return found


def test_a_signal_stops_the_reports_running_side_by_side(small_session, home):
    # the reports run as one run with a process per step: Ctrl-C stops them all, quietly
    shutil.copytree(small_session[0].raw, home.raw)
    proc = subprocess.Popen([SKILLBANK, "run"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        for line in proc.stdout:  # lines come while the runs work
            lines.append(line)
            if line.strip().startswith("step 2/") and "reports" in "".join(lines[-3:]):
                break  # two report steps are running side by side
        assert proc.poll() is None, "".join(lines)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "Stack Trace" not in err, err
    assert err.strip().splitlines()[-1].startswith("skillbank run: stopped by SIGINT"), err
    time.sleep(1.0)
    assert processes_of(home) == [], "a step's process went on after the signal"


def test_a_signal_that_lands_in_a_garbage_collection_callback_still_stops_the_run(capfd):
    """Python discards what a signal handler raises inside a weakref callback (with a traceback
    on stderr): the interrupt must come again, not be lost with the run going on."""
    from dagster._utils.interrupts import raise_interrupts_as

    class Collected:
        pass

    with runner.SignalStop() as stop, pytest.raises(dg.DagsterExecutionInterruptedError):
        with raise_interrupts_as(dg.DagsterExecutionInterruptedError):  # as Dagster runs a step
            thing = Collected()
            gone = weakref.ref(thing, lambda ref: os.kill(os.getpid(), signal.SIGTERM))  # noqa: F841
            del thing
            for _ in range(100):
                time.sleep(0.02)
    assert stop.signum == signal.SIGTERM
    assert "Traceback" not in capfd.readouterr().err


def test_an_interrupt_lost_in_a_ctypes_callback_of_a_step_process_comes_again():
    """A step's process (it loads the code location) interrupted while numba's compiler
    calls back into Python: the interrupt raised in the ctypes callback is lost there, so it
    comes again, and no traceback is printed (CI found one in a Ctrl-C'd `skillbank run`)."""
    script = """
import ctypes, os, signal, sys, time
import dagster as dg
from dagster._utils.interrupts import raise_interrupts_as
import pipelines.definitions  # what a step's process loads
callback = ctypes.CFUNCTYPE(None)(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(0.2)))
try:
    with raise_interrupts_as(dg.DagsterExecutionInterruptedError):  # as Dagster runs a step
        callback()
        for _ in range(100):
            time.sleep(0.02)
except dg.DagsterExecutionInterruptedError:
    print("interrupted")
    sys.exit(0)
print("went on")
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO_ROOT, timeout=120)
    assert done.stdout.strip() == "interrupted", done.stdout + done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr


# --- 6. files still being written are waited for ------------------------------------------


def test_run_waits_for_a_file_still_being_copied_in(small_session, home, capsys):
    source = a_recording(small_session)
    target = home.raw / "lab" / source.name
    target.parent.mkdir(parents=True)
    target.write_bytes(b"")  # the copy has begun
    data = source.read_bytes()

    def copy_slowly():
        time.sleep(1.0)
        with open(target, "ab") as f:
            for i in range(0, len(data), len(data) // 3 + 1):
                f.write(data[i : i + len(data) // 3 + 1])
                f.flush()
                time.sleep(0.5)

    writer = threading.Thread(target=copy_slowly)
    writer.start()
    try:
        with dg.instance_for_test() as instance:
            runner.register(instance, home)
            assert instance.get_dynamic_partitions("recordings") == [target.stem]
    finally:
        writer.join()
    assert not home.quarantine.exists()  # not "empty file (0 bytes)"
    (entry,) = json.loads((home.root / "registry.json").read_text()).values()
    assert entry["size"] == len(data)  # all of it, not what had arrived
    assert f"waiting for raw/lab/{source.name}" in capsys.readouterr().out


@pytest.mark.slow
def test_a_file_that_never_settles_is_left_for_the_next_run(home, monkeypatch, capsys):
    monkeypatch.setattr(runner, "SETTLE_WAIT_MAX_S", 2.0, raising=False)
    monkeypatch.setenv("DAGSTER_HOME", str(home.dagster_home))
    growing = home.raw / "lab" / "growing.mcap"
    growing.parent.mkdir(parents=True)
    stop = threading.Event()

    def keep_writing():
        with open(growing, "ab") as f:
            while not stop.is_set():
                f.write(b"x" * 100)
                f.flush()
                time.sleep(0.2)

    writer = threading.Thread(target=keep_writing)
    writer.start()
    try:
        cli.main(["run", "--json"])
        summary = json.loads(capsys.readouterr().out)
        cli.main(["run"])
        text = capsys.readouterr().out
    finally:
        stop.set()
        writer.join()
    assert (
        summary["unsettled"] == ["raw/lab/growing.mcap"] and summary["recordings"] == 0 and summary["quarantined"] == {}
    )
    assert "left for the next run: raw/lab/growing.mcap (still being written after 2 s)" in text
    assert not (home.root / "registry.json").exists() and not home.quarantine.exists()


def test_figures_without_a_run_is_one_line(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "pipelines.app.cli", "figures"],
        capture_output=True,
        text=True,
        env={**os.environ, "SKILLBANK_HOME": str(tmp_path)},
    )
    assert result.returncode == 2 and "no headline report yet" in result.stderr and len(result.stderr.splitlines()) == 1


def test_figures_save_and_docs_without_a_run_or_a_snapshot_are_one_line(tmp_path):
    env = {**os.environ, "SKILLBANK_HOME": str(tmp_path / "home")}
    for flags, message in (
        (["--save", str(tmp_path / "snapshot")], "yet (run `skillbank run` first)"),
        (["--docs", str(tmp_path / "nothing")], "no snapshot"),
    ):
        result = subprocess.run(
            [sys.executable, "-m", "pipelines.app.cli", "figures", *flags], capture_output=True, text=True, env=env
        )
        assert result.returncode == 2 and message in result.stderr and len(result.stderr.splitlines()) == 1, (
            result.stderr
        )
    assert not (tmp_path / "snapshot").exists()
