"""The promotion gate: a re-trained model becomes current only if it does not make known
skills worse (DESIGN.md, "How results are earned").

The evaluation set grows with the loop (``evaluation_items``):
  heldout    the held-out plan's single-skill recordings, whole (their skill is the plan's)
  confirmed  every segment a person confirmed or relabelled as a skill of the library
  template   every segment a person declared a new skill: it is in the candidate's training
             set, so it is scored by a model fitted without its recording's templates
             (leave one recording out, ``GateInputs.left_out``)

``decide`` compares the candidate with the current model on the items whose skill the
current model knows (known-skill accuracy), and checks that the new skills, the ones the
change was made for, are recognised in their left-out recordings. It passes when known-skill
accuracy falls by at most ``GateConfig.margin`` and every new skill that can be checked (its
templates come from two recordings or more) is recognised; a new skill taught from one
recording cannot be checked by leaving it out, and the reason says so. The margin is a
stated policy (how much worse a person accepts), not a figure fitted to a data set.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from skillbank.columns import Columns
from skillbank.learning.library import pieces_as_library_series
from skillbank.parameters import setting

GATE_COLUMNS: Columns = {
    "item_id": "<recording> for a whole recording, <recording>#<segment> for a decided segment",
    "recording_id": "the recording",
    "source": "heldout (a held-out plan's recording), confirmed (a person's decision), template (declared new)",
    "skill": "the true skill: the plan's, or the person's",
    "start_s": "segment start on the recording's clock, s (the recording's first sample for a whole one)",
    "end_s": "segment end, s",
    "known": "the current model knows the skill: the item counts for known-skill accuracy",
    "current": "what the current model reads (empty: no current model)",
    "candidate": "what the candidate reads (a template: the candidate fitted without its recording)",
}


@dataclass(frozen=True)
class GateConfig:
    # a stated policy, how much worse a person accepts, not a figure fitted to a data set
    margin: float = setting(0.02, "known-skill accuracy may fall by at most this (a fraction: 0.02 is 2 points)")
    new_skill_recall: float = setting(0.5, "of a new skill's left-out templates, at least this share read as it")


def heldout_single_skills(catalogue: pd.DataFrame) -> pd.DataFrame:
    """The catalogue's rows of the held-out split that are one labelled skill each."""
    return catalogue[(catalogue["split"] == "heldout") & (catalogue["kind"] == "skill") & (catalogue["label"] != "")]


def evaluation_items(catalogue: pd.DataFrame, decided: list[pd.DataFrame]) -> pd.DataFrame:
    """The items (``GATE_COLUMNS`` up to ``end_s``): held-out single skills of the catalogue,
    then every decided segment of ``decided`` (``review.tables.decision_table``s)."""
    heldout = heldout_single_skills(catalogue)
    rows = [
        {"item_id": r, "recording_id": r, "source": "heldout", "skill": s, "start_s": -np.inf, "end_s": np.inf}
        for r, s in zip(heldout["recording_id"], heldout["label"])
    ]
    for table in decided:
        rows += [
            {
                "item_id": f"{s.recording_id}#{s.segment}",
                "recording_id": s.recording_id,
                "source": "template" if s.template else "confirmed",
                "skill": s.skill,
                "start_s": float(s.start_s),
                "end_s": float(s.end_s),
            }
            for s in table.itertuples()
        ]
    return pd.DataFrame(rows, columns=list(GATE_COLUMNS)[:6])


def item_spans(items: pd.DataFrame, t: np.ndarray) -> list[tuple[int, int]]:
    """Sample spans (a, b) of one recording's items on its preprocessed clock ``t``: a
    segment from its first sample at or after start_s to its first at or after end_s."""
    a = np.searchsorted(t, items["start_s"].to_numpy(), side="left")
    b = np.searchsorted(t, items["end_s"].to_numpy(), side="left")
    return [(int(x), int(max(y, x + 2))) for x, y in zip(a, np.minimum(b, len(t)))]


def with_tables(items: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The items whose recording has a preprocessed table of two samples or more."""
    readable = {r for r, t in tables.items() if t is not None and len(t) >= 2}
    return items[items["recording_id"].isin(readable)].reset_index(drop=True)


def readings(
    read: Callable[[np.ndarray, list[tuple[int, int]]], list[str]],
    items: pd.DataFrame,
    tables: dict[str, pd.DataFrame],
    channels: tuple[str, ...] = ("x", "y", "z"),
) -> list[str]:
    """The skill ``read(series, spans)`` gives each item, a recording's items in one batch."""
    out = pd.Series("", index=items.index, dtype=object)
    for recording, mine in items.groupby("recording_id", sort=False):
        table = tables[str(recording)]
        out[mine.index] = read(table[list(channels)].to_numpy(), item_spans(mine, table["t"].to_numpy()))
    return [str(s) for s in out]


def classifier_reader(classifier, length: int, alignment: str) -> Callable:
    """``read`` for ``readings`` of a Detach-ROCKET classifier alone, of library series of
    ``length`` and ``alignment``: the skill of the best decision score."""

    def read(series: np.ndarray, spans: list[tuple[int, int]]) -> list[str]:
        X = np.stack([p.T for p in pieces_as_library_series(series, spans, length, alignment)])
        scores = classifier.decision_from_kept(classifier.kept_features(X))
        return [str(classifier.classes_[i]) for i in scores.argmax(axis=1)]

    return read


def recognizer_reader(recognizer) -> Callable:
    """``read`` for ``readings`` of a ``Recognizer``: the skill it names, as a proposal does
    (the classifier's, or its templates' where they leave no doubt)."""

    def read(series: np.ndarray, spans: list[tuple[int, int]]) -> list[str]:
        return [c.skill for c in recognizer.classify_pieces(series, spans)]

    return read


def left_out_readings(
    items: pd.DataFrame, tables: dict[str, pd.DataFrame], refit: Callable[[str], Callable], skills: set[str]
) -> dict[str, str]:
    """{template item_id: the skill read by ``refit(recording)``, a model fitted without that
    recording's templates}, for the templates of ``skills`` (the new ones) that can be
    checked this way: of a skill taught from two recordings or more (each is a fit)."""
    templates = items[(items["source"] == "template") & items["skill"].isin(skills)]
    recordings_of = templates.groupby("skill")["recording_id"].nunique()
    checkable = templates[templates["skill"].map(recordings_of) >= 2]
    out: dict[str, str] = {}
    for recording, mine in checkable.groupby("recording_id", sort=True):
        out.update(zip(mine["item_id"], readings(refit(str(recording)), mine, tables)))
    return out


@dataclass
class GateInputs:
    """The items and what each model reads: ``current`` None when there is no current model,
    ``left_out`` the templates' readings by the candidate fitted without their recording."""

    items: pd.DataFrame
    candidate: list[str]
    current: list[str] | None
    current_skills: set[str]
    candidate_skills: set[str]
    left_out: dict[str, str] = field(default_factory=dict)  # template item_id -> skill read


@dataclass(frozen=True)
class GateResult:
    passed: bool
    reason: str  # one sentence an operator can act on
    candidate: str
    current: str | None
    n_known: int
    known_current: float | None
    known_candidate: float | None
    margin: float
    new_skills: dict[str, dict] = field(default_factory=dict)  # skill -> {recordings, left_out, recognised, checked}
    pulled: dict[str, int] = field(default_factory=dict)  # new skill -> known items the candidate reads as it

    def to_dict(self) -> dict:
        return asdict(self)


def scored(inputs: GateInputs) -> pd.DataFrame:
    """The items with what each model reads (``GATE_COLUMNS``)."""
    table = inputs.items.copy()
    table["known"] = table["skill"].isin(inputs.current_skills) & (table["source"] != "template")
    table["current"] = inputs.current if inputs.current is not None else ""
    table["candidate"] = [
        inputs.left_out.get(i, "") if src == "template" else read
        for i, src, read in zip(table["item_id"], table["source"], inputs.candidate)
    ]
    return table[list(GATE_COLUMNS)]


def _new_skills(table: pd.DataFrame, new: set[str], recall: float) -> dict[str, dict]:
    out = {}
    for skill in sorted(new):
        mine = table[(table["source"] == "template") & (table["skill"] == skill)]
        recordings = int(mine["recording_id"].nunique())
        recognised = int((mine["candidate"] == skill).sum())
        out[skill] = {
            "recordings": recordings,
            "left_out": len(mine),
            "recognised": recognised,
            "checked": recordings >= 2,
            "passed": recordings < 2 or recognised >= recall * len(mine),
        }
    return out


def _percent(x: float) -> str:
    return f"{100 * x:.0f} %"


def decide(inputs: GateInputs, candidate: str, current: str | None, config: GateConfig = GateConfig()) -> GateResult:
    """The gate's verdict on ``candidate`` against ``current`` (model versions)."""
    table = scored(inputs)
    known = table[table["known"]]
    if inputs.current is None or not len(known):
        why = "no current model" if inputs.current is None else "no item of a known skill to compare on"
        return GateResult(
            True, f"{why}: the candidate becomes current", candidate, current, len(known), None, None, config.margin
        )
    new = inputs.candidate_skills - inputs.current_skills
    before = float((known["current"] == known["skill"]).mean())
    after = float((known["candidate"] == known["skill"]).mean())
    skills = _new_skills(table, new, config.new_skill_recall)
    # known items the current model read right and the candidate reads as a new skill
    pulled = {s: int(((known["candidate"] == s) & (known["current"] == known["skill"])).sum()) for s in sorted(new)}
    worse = after < before - config.margin - 1e-12
    missed = [s for s, v in skills.items() if not v["passed"]]
    reason = _reason(len(known), before, after, skills, pulled, worse, missed, config)
    return GateResult(
        not (worse or missed), reason, candidate, current, len(known), before, after, config.margin, skills, pulled
    )


def _reason(n, before, after, skills, pulled, worse, missed, config) -> str:
    """The verdict in a sentence, with what a person can do about a refusal."""
    change = f"known-skill accuracy from {_percent(before)} to {_percent(after)} on {n} item{'s' * (n != 1)}"
    unchecked = [s for s, v in skills.items() if not v["checked"]]
    if worse:
        blamed = max(pulled, key=lambda s: pulled[s]) if pulled and max(pulled.values()) else None
        what = f"this template would drop {change}"
        if blamed:
            what += f" ({pulled[blamed]} now read as {blamed}): teach one more demonstration of {blamed} or relabel"
        else:
            what += f" (more than the {100 * config.margin:.0f}-point margin)"
        return what
    if missed:
        s = missed[0]
        return (
            f"{s} is not recognised in its left-out recordings ({skills[s]['recognised']} of {skills[s]['left_out']}): "
            f"teach one more demonstration of {s} or relabel"
        )
    said = f"{change} (margin {100 * config.margin:.0f} points)"
    if unchecked:
        said += (
            f"; {', '.join(unchecked)} taught from one recording: not checked by leaving it out "
            "(teach one more demonstration to check it)"
        )
    return said


def judge(
    models: Path,
    candidate: str,
    items: pd.DataFrame,
    tables: dict[str, pd.DataFrame],
    training: pd.DataFrame,
    library: pd.DataFrame,
    config: GateConfig = GateConfig(),
) -> tuple[GateResult, pd.DataFrame]:
    """The verdict on the stored ``candidate`` against the current model, and the scored
    items (``GATE_COLUMNS``). ``training`` and ``library``: the candidate's, for the models
    fitted without a recording's templates (with its stored settings)."""
    from dataclasses import fields

    from skillbank.learning.model_store import current_or_none, read_manifest
    from skillbank.learning.recognition import CLASSIFIER, RecognitionConfig, fit_classifier, load_recognizer
    from skillbank.learning.template_distance import TemplateDistance

    def reader(version: str):
        recognizer = load_recognizer(models, version)
        return recognizer_reader(recognizer), set(map(str, recognizer.classifier.classes_)), recognizer

    current = current_or_none(models, CLASSIFIER)
    items = with_tables(items, tables)
    read_candidate, candidate_skills, recognizer = reader(candidate)
    read = readings(read_candidate, items, tables)
    if current is None or current == candidate:
        inputs = GateInputs(items, read, None, set(), candidate_skills)
        result = decide(inputs, candidate, None, config)
        if current == candidate:  # a run again after promotion: nothing to compare with
            result = replace(result, current=current, reason="already the current model")
        return result, scored(inputs)
    stored = read_manifest(models, CLASSIFIER, candidate)["params"]
    settings = RecognitionConfig(**{f.name: stored[f.name] for f in fields(RecognitionConfig) if f.name in stored})

    def refit(recording: str) -> Callable:
        """The candidate without ``recording``'s templates: its classifier fitted again, its
        templates (for the template distance's reading) without them."""
        mine = training["template_id"].astype(str).str.startswith(f"{recording}#")
        ours = library["template_id"].astype(str).str.startswith(f"{recording}#")
        clf = fit_classifier(training[~mine], settings, library[~ours])
        novelty = recognizer.novelty
        if isinstance(novelty, TemplateDistance):
            novelty = novelty.without(f"{recording}#")
        return recognizer_reader(replace(recognizer, classifier=clf, novelty=novelty))

    read_current, current_skills, _ = reader(current)
    inputs = GateInputs(
        items,
        read,
        readings(read_current, items, tables),
        current_skills,
        candidate_skills,
        left_out_readings(items, tables, refit, candidate_skills - current_skills),
    )
    return decide(inputs, candidate, current, config), scored(inputs)
