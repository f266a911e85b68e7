"""When assets rebuild, declared on each asset (declarative automation).

after_upstream  the catalogue, the library and the proposals: after their upstream
                changed and settled. Not ``eager()``: on an asset that reads every
                partition it never fires while any recording lacks an upstream partition
                (DAGSTER_NOTES, section 4). Waiting until no upstream run is in progress
                makes one rebuild out of a batch that lands in steps.
after_change    the training set and the models: after an upstream's content changed
                (its data version: tables and models carry what they hold as their
                version), so a new recording that adds no template re-trains nothing.
report_rebuild  the reports: when what they score changed (``evaluation_recordings``,
                the models they use), and at 02:00 (UTC) if any upstream was updated
                since (``nightly``: a change of code that rebuilt a recording's tables).
                `skillbank run` also makes the reports that do not exist yet.
after_candidate the current models: after a new candidate (the gate decides).
after_decision  the segmentation settings: after new current models or a person's decision.
after_settings  the proposals: after the segmentation settings (which follow the models) changed.
can_be_made     a training set, model or proposal that is missing while its inputs are
                there (a run that was stopped). Not for the catalogue: on a home with no
                recordings yet its inputs are "there" and empty, and the library would
                follow it, fitted on nothing (the library itself never has every input:
                most recordings have no decision).
where_decided   the annotation assets of the recordings people decided on.
after_library   a task program executed again (program_executions) where it was executed
                before, when the library's content (its primitives come from the templates)
                or the current models (which read the execution back) changed. It is first
                executed with its task program (one multi-asset)."""

import dagster as dg

after_upstream = (
    dg.AutomationCondition.any_deps_updated().since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)

NIGHTLY_CRON = "0 2 * * *"
# the key type named: cron_tick_passed leaves it open, since_last_handled takes asset or check keys
cron_tick: dg.AutomationCondition[dg.AssetKey | dg.AssetCheckKey] = dg.AutomationCondition.cron_tick_passed(
    NIGHTLY_CRON
)
nightly = (
    cron_tick.since_last_handled()
    & dg.AutomationCondition.any_deps_match(dg.AutomationCondition.newly_updated()).since_last_handled()
    & ~dg.AutomationCondition.in_progress()
)
# Missing and makeable: its inputs are there, nothing is making it, and its last attempt did
# not fail (a failure is retried when its inputs change, not every tick; a run that
# `skillbank run` stopped is marked canceled, not failed, so it is made again).
can_be_made = (
    dg.AutomationCondition.missing()
    & ~dg.AutomationCondition.any_deps_missing()
    & ~dg.AutomationCondition.in_progress()
    & ~dg.AutomationCondition.execution_failed()
)
# the library (cheap: rebuilt the same, its version stays and nothing follows); a missing
# one whose inputs are there is made (a stopped run: its updates count as handled by it)
library_rebuild = after_upstream | nightly | can_be_made

# An upstream's content changed, not only its materialisation: the catalogue, library,
# training set and models give data versions of what they hold, so a library rebuilt the
# same from a lab's new recording is no change for the training set, the models, the
# proposals or the reports.
deps_changed = dg.AutomationCondition.any_deps_match(dg.AutomationCondition.data_version_changed())
after_change = (
    deps_changed.since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)
# the training set and the models (a change is remembered until they are made: none is missed)
retrain_on_change = after_change | can_be_made

# The current models: when there is a new candidate (the novelty detector completes the pair);
# not when the evaluation set grows (a new recording or decision), which is read when it comes.
# Missing (a home made before the gate) is made once the candidate is there: the recordings'
# tables and decisions it reads are never all there (most recordings have no decision).
EVIDENCE = dg.AssetSelection.assets("annotation_decisions", "preprocessed")
# missing: made once what it reads is there (the evidence aside), and not again after a failure
made_once_there = (
    dg.AutomationCondition.missing()
    & ~dg.AutomationCondition.any_deps_missing().ignore(EVIDENCE)
    & ~dg.AutomationCondition.in_progress()
    & ~dg.AutomationCondition.execution_failed()
)
after_candidate = (
    deps_changed.allow(dg.AssetSelection.assets("novelty_detector")).since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
) | made_once_there

# The segmentation settings (learnt from people's cuts): when the current models change, or a
# person decides (a cut confirmed or moved); not when a recording comes, whose tables count
# only once someone decides on it. Missing: made once the current models are there.
after_decision = (
    (
        deps_changed.allow(dg.AssetSelection.assets("current_models"))
        | dg.AutomationCondition.any_deps_updated().allow(dg.AssetSelection.assets("annotation_decisions"))
    ).since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
) | made_once_there
# The proposals: when the segmentation settings change (their version holds the current
# models', so new models are a change) or the recording's tables; not on current_models
# itself, which would propose once before the settings followed the new models and once after.
after_settings = (
    deps_changed.ignore(dg.AssetSelection.assets("current_models")).since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)

# The reports: when what they score changed (the recordings whose skills are known, the
# models they use), nightly after any upstream update (a change of code that rebuilt a
# recording's tables), and missing ones by `skillbank run`. A recording's own tables are
# read through the catalogue, whose row holds the file's hash: they count only nightly.
# Not since_last_handled: with it the reports were made again after a recording that changed
# nothing (the remembered state outlived the round that handled it); a change that comes
# while a report runs is taken up nightly.
PER_RECORDING_INPUTS = dg.AssetSelection.assets("raw_recording", "trajectories", "preprocessed")
report_inputs_changed = (
    deps_changed.ignore(PER_RECORDING_INPUTS)
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)
report_rebuild = report_inputs_changed | nightly

# Per-recording assets that exist only where a person decided: refreshed when an upstream
# partition changes (a re-trained model's proposals), never created where one is missing.
where_decided = (
    dg.AutomationCondition.any_deps_match(dg.AutomationCondition.newly_updated()).since_last_handled()
    & ~dg.AutomationCondition.any_deps_missing()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)

# A program's execution again, when the library's primitives or the models that read it back
# changed: where it was executed before only (a recording of one skill has a task program and
# never an execution). The same program from the same primitives writes the same bytes.
after_library = (
    ~dg.AutomationCondition.missing()
    & deps_changed.allow(dg.AssetSelection.assets("skill_library", "current_models")).since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)
