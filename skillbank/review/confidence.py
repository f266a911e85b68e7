"""How sure the model is of a proposed segment, in words an operator reads instead of scores.

looks new  the segment was flagged: its novelty score is above the model's novelty threshold
unsure     the best skill's score beats the second best by less than the unsure margin
sure       neither; or the templates named the skill without doubt (``Classification.named_by``
           "template": within the novelty threshold of that skill's templates, beyond every other's)

The unsure margin follows the model: UNSURE_FRACTION of the median margin (best decision
score less the second best) by which the model tells the library's own templates apart,
stored with the model when its segmentation was calibrated (skillbank.learning.calibration).
A library whose skills are hard to tell apart has small margins everywhere; a fixed cut-off
would call all of it unsure. A model that did not store that median uses UNSURE_MARGIN.
"""

from __future__ import annotations

from dataclasses import dataclass

# a segment told apart less than half as surely as the library's own templates: worth a look
# (a choice for the operator's attention, not a measured optimum)
UNSURE_FRACTION = 0.5
# the fallback: ridge decision values are on the scale of the one-vs-rest targets (-1, +1),
# so 0.2 is a tenth of the distance between "this skill" and "not this skill"
UNSURE_MARGIN = 0.2

# the worst word of a recording's segments is the recording's
ORDER = {"looks new": 0, "unsure": 1, "sure": 2}


@dataclass(frozen=True)
class UnsureMargin:
    value: float
    source: str  # where the value comes from, said to the operator

    def to_dict(self) -> dict:
        return {"value": self.value, "source": self.source}


def unsure_margin(model: dict) -> UnsureMargin:
    """The margin below which a segment is unsure, from ``queue.model_calibration(...)``."""
    median = (model.get("segmentation") or {}).get("median_margin") if model.get("stored") else None
    if isinstance(median, (int, float)) and not isinstance(median, bool) and median > 0:
        return UnsureMargin(
            round(UNSURE_FRACTION * float(median), 4),
            f"{UNSURE_FRACTION:g} x the model's median margin on its own templates ({float(median):.2f})",
        )
    return UnsureMargin(UNSURE_MARGIN, "the default (the model stored no margin of its templates)")


def margin_of(ranked_skills: list[str], ranked_scores: list[float]) -> tuple[float | None, str, str]:
    """(best score less the second best, the best skill, the second); None with one skill only."""
    if len(ranked_scores) < 2:
        return None, str(ranked_skills[0]) if len(ranked_skills) else "", ""
    return float(ranked_scores[0]) - float(ranked_scores[1]), str(ranked_skills[0]), str(ranked_skills[1])


def segment_confidence(
    ranked_skills,
    ranked_scores,
    novelty_score: float,
    novel: bool,
    model: dict,
    cut: UnsureMargin,
    named: tuple[str, str] = ("", "classifier"),
) -> dict:
    """One segment's confidence: the word, a line saying why, and the numbers it rests on.
    ``named``: (skill, named_by) of the reading when the templates named it, not the classifier."""
    margin, best, second = margin_of(list(ranked_skills), list(ranked_scores))
    threshold = model.get("threshold") if model.get("stored") else None
    skill, named_by = named
    if named_by == "template" and skill:
        limit = f"{threshold:.2f}" if threshold is not None else "not stored"
        word = "sure"
        text = (
            f"sure: {skill} (its template {novelty_score:.2f} away, every other skill's beyond the threshold "
            f"{limit}; the classifier said {best})"
        )
        # the classifier's margin is between two other skills: no margin of this reading
        margin, second = None, best
    elif novel:
        limit = f"threshold {threshold:.2f}" if threshold is not None else "threshold not stored"
        word, text = "looks new", f"looks new: score {novelty_score:.2f}, {limit}"
    elif margin is not None and margin < cut.value:
        word, text = "unsure", f"unsure: {best} or {second} (margin {margin:.2f}, unsure below {cut.value:.2f})"
    else:
        word = "sure"
        text = f"sure: {best}" + (f" (margin {margin:.2f} over {second})" if margin is not None else "")
    return {
        "confidence": word,
        "confidence_text": text,
        "margin": margin,
        "second_skill": second,
        "novelty_threshold": threshold,
    }


def worst(words: list[str]) -> str:
    """The recording's word: looks new if any segment looks new, else unsure if any is, else sure."""
    return min(words, key=ORDER.__getitem__) if words else "sure"
