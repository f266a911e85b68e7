"""The promotion gate's verdict (skillbank.evaluation.gate): a candidate that reads known
skills worse than the margin allows is refused with a reason a person can act on; one that
does not, and recognises the new skills it was made for, passes."""

import numpy as np
import pandas as pd
import pytest

from skillbank.evaluation.gate import (
    GateConfig,
    GateInputs,
    decide,
    evaluation_items,
    item_spans,
    left_out_readings,
    readings,
    with_tables,
)
from skillbank.review.promotions import read_verdict, write_verdict

KNOWN = {"line_px", "circle_ccw", "updown_z"}


def items(n_known: int, templates: dict[str, list[str]]) -> pd.DataFrame:
    """``n_known`` held-out items of known skills, then template segments {skill: [recording, ...]}."""
    skills = sorted(KNOWN)
    rows = [
        {"item_id": f"h{i}", "recording_id": f"h{i}", "source": "heldout", "skill": skills[i % 3]}
        for i in range(n_known)
    ]
    rows += [
        {"item_id": f"{r}#0", "recording_id": r, "source": "template", "skill": s}
        for s, recordings in templates.items()
        for r in recordings
    ]
    table = pd.DataFrame(rows)
    table["start_s"], table["end_s"] = 0.0, 1.0
    return table


def inputs(table: pd.DataFrame, candidate_wrong: int, new: str = "figure_eight", left_out=None) -> GateInputs:
    truth = list(table["skill"])
    candidate = [new if i < candidate_wrong else s for i, s in enumerate(truth)]
    return GateInputs(table, candidate, truth, set(KNOWN), set(KNOWN) | {new}, left_out or {})


def test_a_template_that_pulls_known_skills_to_itself_is_refused_with_what_to_do():
    table = items(44, {"figure_eight": ["task-1"]})
    result = decide(inputs(table, candidate_wrong=16), "cand", "cur")
    assert not result.passed
    assert result.known_current == 1.0 and result.known_candidate == pytest.approx(28 / 44)
    assert result.pulled == {"figure_eight": 16}
    assert result.reason.startswith("this template would drop known-skill accuracy from 100 % to 64 % on 44 items")
    assert "16 now read as figure_eight" in result.reason
    assert "teach one more demonstration of figure_eight or relabel" in result.reason


def test_within_the_margin_passes_and_says_a_lone_new_skill_is_not_checked():
    table = items(100, {"figure_eight": ["task-1"]})
    result = decide(inputs(table, candidate_wrong=2), "cand", "cur", GateConfig(margin=0.02))
    assert result.passed and result.n_known == 100
    assert result.new_skills["figure_eight"]["checked"] is False
    assert "figure_eight taught from one recording: not checked" in result.reason
    # one more item wrong is past the margin
    assert not decide(inputs(table, candidate_wrong=3), "cand", "cur", GateConfig(margin=0.02)).passed


def test_a_new_skill_taught_twice_must_be_recognised_in_its_left_out_recordings():
    table = items(30, {"figure_eight": ["task-1", "task-2"]})
    recognised = {"task-1#0": "figure_eight", "task-2#0": "figure_eight"}
    assert decide(inputs(table, 0, left_out=recognised), "cand", "cur").passed
    missed = {"task-1#0": "circle_ccw", "task-2#0": "line_px"}
    result = decide(inputs(table, 0, left_out=missed), "cand", "cur")
    assert not result.passed
    assert result.reason.startswith("figure_eight is not recognised in its left-out recordings (0 of 2)")


def test_the_first_model_becomes_current():
    table = items(10, {})
    result = decide(GateInputs(table, list(table["skill"]), None, set(), set(KNOWN)), "cand", None)
    assert result.passed and result.reason.startswith("no current model")


def test_templates_are_not_scored_by_the_model_that_learnt_them():
    # the candidate's own reading of a template is ignored: only the left-out reading counts
    table = items(10, {"figure_eight": ["task-1", "task-2"]})
    result = decide(inputs(table, 0, left_out={}), "cand", "cur")
    assert not result.passed and result.new_skills["figure_eight"]["recognised"] == 0


def test_the_evaluation_set_is_the_heldout_single_skills_and_every_decided_segment():
    catalogue = pd.DataFrame(
        {
            "recording_id": ["h-skill", "h-task", "d-skill", "h-unlabelled"],
            "split": ["heldout", "heldout", "dev", "heldout"],
            "kind": ["skill", "task", "skill", "skill"],
            "label": ["line_px", "task_a", "line_px", ""],
        }
    )
    decided = pd.DataFrame(
        {
            "recording_id": ["lab-1", "lab-1"],
            "segment": [0, 1],
            "skill": ["line_px", "figure_eight"],
            "template": [False, True],
            "start_s": [0.0, 2.5],
            "end_s": [2.5, 6.0],
        }
    )
    table = evaluation_items(catalogue, [decided])
    assert list(table["item_id"]) == ["h-skill", "lab-1#0", "lab-1#1"]
    assert list(table["source"]) == ["heldout", "confirmed", "template"]

    t = np.round(np.arange(0, 601) / 100.0, 6)
    tables = {"lab-1": pd.DataFrame({"t": t, "x": t, "y": 0 * t, "z": 0 * t})}
    readable = with_tables(table, tables)  # h-skill has no table: left out
    assert list(readable["item_id"]) == ["lab-1#0", "lab-1#1"]
    assert item_spans(readable, t) == [(0, 250), (250, 600)]

    def read(series, spans):  # a reader that tells the pieces apart by where they end
        return ["figure_eight" if series[b - 1, 0] > 5 else "line_px" for a, b in spans]

    assert readings(read, readable, tables) == ["line_px", "figure_eight"]
    fitted = []
    left_out = left_out_readings(readable, tables, lambda rec: fitted.append(rec) or read, {"figure_eight"})
    assert left_out == {} and fitted == []  # one recording of figure_eight: no fit, nothing to check
    second = pd.DataFrame(
        {"recording_id": ["lab-2"], "segment": [0], "skill": ["figure_eight"], "template": [True], "start_s": [1.0]}
    ).assign(end_s=5.5)
    tables["lab-2"] = tables["lab-1"]
    twice = with_tables(evaluation_items(catalogue, [decided, second]), tables)
    left_out = left_out_readings(twice, tables, lambda rec: fitted.append(rec) or read, {"figure_eight"})
    assert left_out == {"lab-1#1": "figure_eight", "lab-2#0": "figure_eight"} and fitted == ["lab-1", "lab-2"]
    assert left_out_readings(twice, tables, read, set()) == {}  # not a new skill: no fit


def test_the_verdict_is_kept_beside_the_models(tmp_path):
    table = items(44, {"figure_eight": ["task-1"]})
    result = decide(inputs(table, candidate_wrong=16), "cand", "cur")
    write_verdict(tmp_path, result.to_dict())
    assert read_verdict(tmp_path, "cand") == result.to_dict()
    assert read_verdict(tmp_path, "other") is None
    (tmp_path / "promotion_gate" / "bad.json").write_bytes(b"\xff not json")
    assert read_verdict(tmp_path, "bad") is None
