"""The console logger of every run: Dagster's own, less the promotion gate's refusal.

When the gate refuses a candidate, ``current_models``' blocking check fails its step and
Dagster logs the step's failure with the check's stack trace, then the run's failure. That
is the gate working, said in one line with the reason by `skillbank run` (and in full in the
UI, where the check's metadata and the run's events stay as they are); on the console the
trace read as a crash. Every other failure is printed as before.
"""

from __future__ import annotations

import logging

import dagster as dg

GATED_STEP = "current_models"  # its blocking check promotion_gate refuses a candidate by failing it
CHECK_FAILED = "DagsterAssetCheckFailedError"


def is_gate_refusal(record: logging.LogRecord) -> bool:
    """True for the log records of a run stopped only by the gate: the gated step's failure by
    its check, and the run's failure that names that step alone."""
    event = (getattr(record, "dagster_meta", None) or {}).get("dagster_event")
    if event is None:
        return False
    if event.event_type == dg.DagsterEventType.STEP_FAILURE:
        failure = event
    elif event.event_type == dg.DagsterEventType.RUN_FAILURE:
        data = event.event_specific_data
        failure = getattr(data, "first_step_failure_event", None)
        if not str(event.message or "").endswith(f"Steps failed: [{GATED_STEP!r}]."):
            return False
    else:
        return False
    error = failure.step_failure_data.error if failure is not None and failure.step_failure_data else None
    return (
        failure is not None and failure.step_key == GATED_STEP and error is not None and error.cls_name == CHECK_FAILED
    )


@dg.logger(
    config_schema=dg.colored_console_logger.config_schema,
    description="Dagster's colored console logger, without the promotion gate's refusal (the gate working)",
)
def console(init_context: dg.InitLoggerContext) -> logging.Logger:
    out = dg.colored_console_logger.logger_fn(init_context)
    out.addFilter(lambda record: not is_gate_refusal(record))
    return out
