"""The model remembers how its inputs were made: a model trained on templates preprocessed
at 50 Hz (the preprocessed asset's Launchpad config) records it, and `classify` preprocesses
what it is given the same way; and the figures the model was calibrated to are shown to
the operator (`skillbank review show`, the review page)."""

import json
import shutil
from dataclasses import asdict, replace
from types import SimpleNamespace

import dagster as dg
import numpy as np
import pandas as pd
import pytest
from conftest import serving
from test_annotations import REC
from test_review_page import make_home

FIFTY_HZ = {"target_rate_hz": 50.0}
SMALL = {"num_kernels": 500}  # a small model: the pipeline's 10,000 kernels take minutes on two cores


@pytest.fixture(scope="module")
def trained(small_session, tmp_path_factory):
    """The small session's recordings through the pipeline's own assets, in process, with the
    preprocessed asset configured at 50 Hz: the home, the session's specs and results, each
    model asset's metadata, and ``run`` (assets, ops config, tags) -> success on the same
    instance."""
    from pipelines.app.runner import QUIET, register
    from pipelines.definitions import defs
    from skillbank.home import Home

    _, specs, results = small_session
    home = Home(tmp_path_factory.mktemp("home"))
    (home.raw / "small").mkdir(parents=True)
    for result in results:
        shutil.copy2(result.path, home.raw / "small" / result.path.name)  # mtime kept: settled, nothing to wait for
    with pytest.MonkeyPatch.context() as env, dg.instance_for_test() as instance:
        env.setenv("SKILLBANK_HOME", str(home.root))
        env.delenv("DAGSTER_HOME", raising=False)
        env.delenv("SKILLBANK_LAKE", raising=False)
        register(instance, home, progress=False)
        keys = instance.get_dynamic_partitions("recordings")
        job = defs.resolve_implicit_global_asset_job_def()

        def run(assets, ops=None, **tags) -> bool:
            return job.execute_in_process(
                instance=instance,
                asset_selection=[dg.AssetKey(a) for a in assets],
                run_config={**QUIET, "ops": ops or {}},
                tags=tags,
                raise_on_error=False,
            ).success

        assert run(
            ["raw_recording", "trajectories", "preprocessed"],
            {"preprocessed": {"config": FIFTY_HZ}},
            **{"dagster/asset_partition_range_start": keys[0], "dagster/asset_partition_range_end": keys[-1]},
        )
        assert run(["raw_recordings", "evaluation_recordings"])
        assert run(
            ["skill_library", "training_set", "skill_classifier", "novelty_detector", "current_models"],
            {
                "training_set": {"config": {"per_template": 10}},
                "skill_classifier": {"config": SMALL},
                "novelty_detector": {"config": SMALL},
            },
        )
        metadata = {
            name: instance.get_latest_materialization_event(dg.AssetKey(name)).asset_materialization.metadata
            for name in ("skill_classifier", "novelty_detector")
        }
        yield SimpleNamespace(home=home, specs=specs, results=results, metadata=metadata, run=run, instance=instance)


def _a_demonstration(specs, results):
    """(t, positions) at 1 kHz of the novice's circle: a recording no template comes from."""
    from skillbank.recordings.bag import read_recording

    (path,) = [r.path for s, r in zip(specs, results) if s.role != "library" and s.kind == "skill"]
    state = read_recording(path).state
    return state.t, state.tcp_position


def test_the_model_preprocesses_as_its_templates_were(trained):
    from skillbank.learning.library import SERIES_FORMAT
    from skillbank.learning.model_store import read_manifest
    from skillbank.learning.preprocess import PreprocessConfig, preprocess
    from skillbank.learning.recognition import load_recognizer

    home, specs, results, metadata = trained.home, trained.specs, trained.results, trained.metadata
    fifty = PreprocessConfig(**FIFTY_HZ)
    manifest = read_manifest(home.models, "skill_classifier")
    assert manifest["params"]["preprocess"] == asdict(fifty) and manifest["params"]["series_format"] == SERIES_FORMAT
    assert metadata["skill_classifier"]["preprocess"].value == asdict(fifty)
    recognizer = load_recognizer(home.models)
    assert recognizer.preprocess == fifty  # not PreprocessConfig(), the 100 Hz default

    t, xyz = _a_demonstration(specs, results)
    assert np.median(np.diff(t)) == pytest.approx(1e-3)
    at_1khz = recognizer.classify(t, xyz)
    at_50hz = recognizer.classify(t[::20], xyz[::20])  # the same demonstration sampled at 50 Hz
    assert at_1khz.skill == at_50hz.skill
    assert at_1khz.scores == pytest.approx(at_50hz.scores, abs=0.02)
    # what the templates went through: trimmed and downsampled at 50 Hz, the grid segment works on too
    _, series = preprocess(t, xyz, fifty)
    assert at_1khz.scores == pytest.approx(recognizer.classify_preprocessed(series).scores, abs=1e-9)
    assert recognizer.segment(t, xyz).rate_hz == pytest.approx(50.0)


def test_the_version_depends_on_the_preprocessing():
    import pandas as pd

    from skillbank.learning.preprocess import PreprocessConfig
    from skillbank.learning.recognition import RecognitionConfig, model_version

    training = pd.DataFrame(
        {"template_id": ["a"], "skill": ["s"], "template_version": ["v"], "x": [[0.0]], "y": [[0.0]], "z": [[0.0]]}
    )
    config = RecognitionConfig()
    versions = {
        model_version(training, config, PreprocessConfig(**change))
        for change in ({}, FIFTY_HZ, {"idle_speed_fraction": 0.05}, {"min_motion_s": 0.3})
    }
    assert len(versions) == 4


def test_a_manifest_without_the_inputs_gives_the_defaults(trained, tmp_path):
    from skillbank.learning.model_store import ModelError, current_version
    from skillbank.learning.preprocess import PreprocessConfig
    from skillbank.learning.recognition import load_recognizer

    models = tmp_path / "models"
    shutil.copytree(trained.home.models, models)
    path = models / "skill_classifier" / f"{current_version(models, 'skill_classifier')}.json"
    manifest = json.loads(path.read_text())
    older = {k: v for k, v in manifest["params"].items() if k not in ("preprocess", "series_format")}
    path.write_text(json.dumps({**manifest, "params": older}))  # as written before they were recorded
    assert load_recognizer(models).preprocess == PreprocessConfig()
    path.write_text(json.dumps({**manifest, "params": {**older, "series_format": -1}}))
    with pytest.raises(ModelError, match="format -1"):  # series made another way than this skillbank makes them
        load_recognizer(models)


def test_templates_preprocessed_differently_make_no_model(trained):
    """One template's recording preprocessed again at the default 100 Hz: the classifier
    refuses to fit on templates made two ways, and says which (the 50 Hz table is put back)."""
    library = next(s.recording_id for s in trained.specs if s.role == "library")
    tagged = {"dagster/partition": library}
    assert trained.run(["preprocessed"], **tagged)
    assert not trained.run(["skill_classifier"], {"skill_classifier": {"config": SMALL}})
    (failure,) = [
        e
        for e in trained.instance.all_logs(trained.instance.get_runs(limit=1)[0].run_id)
        if e.dagster_event and e.dagster_event.is_step_failure
    ]
    message = failure.dagster_event.step_failure_data.error.message
    assert "preprocessed with different settings" in message and library in message
    assert trained.run(["preprocessed"], {"preprocessed": {"config": FIFTY_HZ}}, **tagged)


# --- the calibrated values, shown to the operator ---------------------------------------------


def test_the_novelty_detector_asset_says_what_it_was_calibrated_to(trained):
    shown = trained.metadata["novelty_detector"]
    threshold, segmentation = shown["threshold"].value, shown["segmentation"].value
    line = shown["calibrated"].value  # the line `skillbank review show` prints
    calibration = shown["calibration"].value
    assert line.startswith(
        f"novelty threshold {threshold:.2f} (distance to the nearest template; in calibration it flags "
        f"{100 * calibration['known_flagged']:.0f} % of the library's own templates"
    )
    assert line.endswith(
        f"at least {segmentation['min_size_s']:.2f} s, at most {segmentation['max_size_s']:.2f} s long"
    )


def _calibrated_model(home, version="model-1"):
    """A real novelty detector, calibrated on small features of three skills of two templates,
    stored as the model ``version`` (the one the proposal of ``make_home`` names)."""
    from skillbank.learning.calibration import SegmentCalibration
    from skillbank.learning.novelty import NoveltyDetector
    from skillbank.learning.recognition import save_novelty

    rng = np.random.default_rng(0)
    y = np.repeat(["line_px", "circle_cw", "updown_z"], 20)
    groups = np.array([f"{s}-{i // 10}" for i, s in enumerate(y)])
    features = rng.normal(size=(60, 4)) + 4 * np.repeat(np.eye(3, 4), 20, axis=0)
    detector = NoveltyDetector().fit(features, y, groups)
    segmentation = SegmentCalibration(
        shortest_template_s=2.5,
        longest_template_s=6.0,
        median_margin=0.8,
        n_templates=6,
        min_size_s=2.0,
        max_size_s=12.0,
        segment_penalty=1.0,
        refine_s=1.0,
    )
    save_novelty(home.models, version, detector, segmentation.to_dict())
    return detector


def test_review_show_says_what_the_model_was_calibrated_to(tmp_path, monkeypatch, capsys):
    from pipelines.app import cli

    home = make_home(tmp_path / "home")
    monkeypatch.setenv("SKILLBANK_HOME", str(home.root))
    monkeypatch.delenv("SKILLBANK_LAKE", raising=False)
    assert cli.main(["review", "show", REC]) == 0
    assert "model: its novelty threshold and segmentation are not stored" in capsys.readouterr().out

    detector = _calibrated_model(home)
    assert cli.main(["review", "show", REC]) == 0
    (line,) = [text for text in capsys.readouterr().out.splitlines() if text.startswith("  model: ")]
    assert line.startswith(
        f"  model: novelty threshold {detector.threshold_:.2f} (flags 5 % of unseen demonstrations of known skills"
    )
    assert "median of 3" in line and line.endswith("segments at least 2.00 s, at most 12.00 s long")

    assert cli.main(["review", "show", REC, "--json"]) == 0
    model = json.loads(capsys.readouterr().out)["model"]
    assert model["version"] == "model-1" and model["threshold"] == pytest.approx(detector.threshold_)
    assert model["n_neighbors"] == detector.n_neighbors_ and model["calibration"]["false_alarm_rate"] == 0.05
    assert model["segmentation"]["min_size_s"] == 2.0 and model["segmentation"]["max_size_s"] == 12.0

    # settings learnt from people's cuts for the model: said, with how many taught them
    from skillbank.learning.recognition import library_calibration, save_learnt_segmentation

    library = library_calibration(home.models, "model-1")
    save_learnt_segmentation(home.models, "model-1", replace(library, learnt_from={"confirmations": 3}))
    assert cli.main(["review", "show", REC]) == 0
    (line,) = [text for text in capsys.readouterr().out.splitlines() if text.startswith("  model: ")]
    assert line.endswith(
        "segments at least 2.00 s, at most 12.00 s long; cuts learnt from 3 confirmed task demonstration(s)"
    )


def test_the_review_page_shows_it_as_text(tmp_path):
    import urllib.request

    from pipelines.app.review_app import create_app
    from skillbank.learning.recognition import Classification, RecognizedSegment, RecognizedSegmentation
    from skillbank.segmentation.change_points import SegmentConfig
    from skillbank.segmentation.proposals import proposal_tables

    home = make_home(tmp_path / "home")
    detector = _calibrated_model(home)
    with serving(create_app(home)) as url:
        page = urllib.request.urlopen(f"{url}/recording/{REC}", timeout=10).read().decode()
        data = json.loads(urllib.request.urlopen(f"{url}/api/recording/{REC}", timeout=10).read())
    (shown,) = [line for line in page.splitlines() if 'id="model"' in line]
    assert f"Model model-1: novelty threshold {detector.threshold_:.2f} (flags 5 %" in shown
    assert "at most 12.00 s long." in shown and data["model"]["segmentation"]["max_size_s"] == 12.0

    # a model version from the lake is data, not markup: shown escaped (and no manifest of that name is read)
    t = np.round(np.arange(0, 300) / 100.0, 6)
    found = RecognizedSegmentation(
        change_points=(),
        change_points_s=(),
        method="pelt",
        rate_hz=100.0,
        min_size=200,
        segments=(RecognizedSegment(0.0, 2.99, 0, len(t), Classification("line_px", {"line_px": 1.0}, 1.0, False)),),
    )
    proposal, predictions = proposal_tables(REC, t, found, SegmentConfig(), "<b>x</b>")
    proposal.to_parquet(home.lake / "segment_proposals" / f"{REC}.parquet")
    predictions.to_parquet(home.lake / "segment_predictions" / f"{REC}.parquet")
    with serving(create_app(home)) as url:
        page = urllib.request.urlopen(f"{url}/recording/{REC}", timeout=10).read().decode()
    assert (
        "<b>x</b>" not in page
        and "Model &lt;b&gt;x&lt;/b&gt;: its novelty threshold and segmentation are not stored." in page
    )


def test_segmentation_settings_without_decisions_are_the_library_calibration(trained):
    """The asset keeps the library's settings beside the model when no one decided a cut; on
    the session's task, settings learnt from its true cuts cut it no worse, and the
    recognizer that remembers scores cuts as the plain one does."""
    from skillbank.lake import PREPROCESSED, table_path
    from skillbank.learning.confirmed_cuts import confirmed_cuts, learn_from_cuts
    from skillbank.learning.recognition import (
        learnt_segmentation_path,
        library_calibration,
        load_recognizer,
        remembering,
    )
    from skillbank.recordings.bag import read_ground_truth

    assert trained.run(["segmentation_settings"])
    shown = trained.instance.get_latest_materialization_event(dg.AssetKey("segmentation_settings"))
    assert shown.asset_materialization.metadata["learnt"].value is False
    recognizer = load_recognizer(trained.home.models)
    library = library_calibration(trained.home.models, recognizer.version)
    assert learnt_segmentation_path(trained.home.models, recognizer.version).exists()
    assert recognizer.segmentation == library.config()
    ((spec, result),) = [(s, r) for s, r in zip(trained.specs, trained.results) if s.kind == "task"]
    table = pd.read_parquet(table_path(trained.home.lake, PREPROCESSED, spec.recording_id))
    starts = [s["start_s"] for s in read_ground_truth(result.path)["skills"]]
    task = confirmed_cuts(spec.recording_id, table["t"].to_numpy(), table[["x", "y", "z"]].to_numpy(), starts)
    remembered = remembering(recognizer)
    learnt = learn_from_cuts(library, [task], remembered.cuts)
    assert learnt.learnt_from["error_after_s"] <= learnt.learnt_from["error_before_s"]
    assert (
        remembered.cuts(task.t, task.xyz, learnt.config())
        == recognizer.segment_preprocessed(task.t, task.xyz, learnt.config()).change_points_s
    )
