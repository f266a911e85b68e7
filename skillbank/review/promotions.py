"""What became current and why: the promotion gate's verdicts, and people's decisions to
promote a model the gate refused.

models/promotion_gate/<version>.json      the gate's verdict on candidate <version>
                                          (skillbank.evaluation.gate.GateResult as a dict)
annotations/promotions/<version>.json     a person's "promote it anyway": who, when, why,
                                          and the verdict they overrode (kept for ever)

`skillbank review` and the review page say the newest refusal (``refusal``); the
``current_models`` asset promotes a refused candidate only with a promotion decision.
"""

from __future__ import annotations

import json
import re
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from skillbank.io import atomic_write_bytes
from skillbank.review.decisions import REVIEWER, DecisionError

GATE_FOLDER = "promotion_gate"
PROMOTIONS = "promotions"
VERSION = r"^[A-Za-z0-9_.-]{1,64}$"  # a model version (skillbank.learning.model_store)


def verdict_path(models: Path, candidate: str) -> Path:
    return Path(models) / GATE_FOLDER / f"{candidate}.json"


def write_verdict(models: Path, verdict: dict) -> Path:
    """The gate's verdict on ``verdict["candidate"]``, beside the models."""
    return atomic_write_bytes(verdict_path(models, verdict["candidate"]), json.dumps(verdict, indent=1).encode())


def read_verdict(models: Path, candidate: str) -> dict | None:
    """A stored verdict, or None when there is none or it cannot be read."""
    try:
        verdict = json.loads(verdict_path(models, candidate).read_bytes())
    except (OSError, ValueError):
        return None
    return verdict if isinstance(verdict, dict) else None


class Promotion(BaseModel):
    """A person's decision to make a refused candidate current."""

    model_config = ConfigDict(extra="forbid")
    format: Literal["skillbank.promotion/1"] = "skillbank.promotion/1"
    version: str = Field(pattern=VERSION)
    reviewer: str = Field(pattern=REVIEWER)
    decided_at: datetime
    reason: str = Field(default="", max_length=500)
    verdict: str = Field(default="", max_length=2000)  # the gate's reason, as the person saw it


def promotion_path(annotations: Path, version: str) -> Path:
    return Path(annotations) / PROMOTIONS / f"{version}.json"


def promotion_of(annotations: Path, version: str) -> Promotion | None:
    """The promotion decision of ``version``, or None (none, or a file that is not one)."""
    try:
        return Promotion.model_validate_json(promotion_path(annotations, version).read_bytes())
    except (OSError, ValidationError):
        return None


def refusal(models: Path, annotations: Path, current: str | None) -> dict | None:
    """The newest verdict if it refused a candidate that is not current and that nobody
    promoted (what an operator should hear about), else None."""
    verdicts = sorted(Path(models, GATE_FOLDER).glob("*.json"), key=lambda p: (p.stat().st_mtime, p.name))
    if not verdicts:
        return None
    newest = verdicts[-1].stem
    verdict = read_verdict(models, newest)
    if verdict is None or verdict.get("passed", True) or newest == current:
        return None
    return None if promotion_of(annotations, newest) is not None else verdict


def promote_anyway(models: Path, annotations: Path, version: str, reviewer: str, reason: str = "") -> Path:
    """Write a person's promotion of the refused candidate ``version`` (refused: there is no
    refused verdict of it; the next `skillbank run` or the daemon makes it current)."""
    verdict = read_verdict(models, version) if _is_version(version) else None
    if verdict is None:
        raise DecisionError(f"{version!r}: no verdict of the promotion gate on a model of that version")
    if verdict.get("passed"):
        raise DecisionError(f"{version}: the gate passed it, nothing to override")
    try:
        promotion = Promotion(
            version=version,
            reviewer=reviewer,
            decided_at=datetime.now(UTC),
            reason=reason,
            verdict=str(verdict.get("reason", "")),
        )
    except ValidationError as exc:
        raise DecisionError(f"promotion of {version}: {exc.errors()[0]['loc'][0]}: {exc.errors()[0]['msg']}") from None
    return atomic_write_bytes(promotion_path(annotations, version), promotion.model_dump_json(indent=1).encode())


def _is_version(text: str) -> bool:
    return bool(re.match(VERSION, text)) and ".." not in text


def refusal_line(models: Path, annotations: Path) -> str | None:
    """The newest refusal (``refusal``) in words an operator can act on, or None; what
    `skillbank review list`, `review gate` and the review page's queue say."""
    from skillbank.learning.model_store import current_or_none

    verdict = refusal(models, annotations, current_or_none(models, "skill_classifier"))
    if verdict is None:
        return None
    return (
        f"re-trained model {verdict['candidate']} NOT made current (still {verdict['current']}): {verdict['reason']}"
        f"\n  to use it anyway: skillbank review promote {verdict['candidate']} --reviewer NAME [--reason TEXT]"
    )
