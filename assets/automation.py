"""When assets rebuild, declared on each asset (declarative automation).

after_upstream  the catalogue, library, training set, models and proposals: after their
                upstream changed and settled. Not ``eager()``: on an asset that reads every partition it never
                fires while any recording lacks an upstream partition (DAGSTER_NOTES,
                section 4). Waiting until no upstream run is in progress makes one rebuild
                out of a batch that lands in steps.
nightly         at 02:00 (UTC), only if an upstream changed since the last time: the
                reports (each refits its own models, minutes on a lab's library, so not on
                every decision, nor in the way of a re-training: they share its pool), and
                a second chance for the models if a change was missed. `skillbank run`
                also makes the reports that do not exist yet.
can_be_made     a training set, model or proposal that is missing while its inputs are
                there (a run that was stopped). Not for the catalogue: on a home with no
                recordings yet its inputs are "there" and empty, and the library would
                follow it, fitted on nothing (the library itself never has every input:
                most recordings have no decision).
where_decided   the annotation assets of the recordings people decided on.
"""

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
# the library, the training set and the models; a missing training set or model whose inputs are
# there is made (a stopped run: the updates it made to their inputs count as handled by it)
retrain = after_upstream | nightly | can_be_made

# Per-recording assets that exist only where a person decided: refreshed when an upstream
# partition changes (a re-trained model's proposals), never created where one is missing.
where_decided = (
    dg.AutomationCondition.any_deps_match(dg.AutomationCondition.newly_updated()).since_last_handled()
    & ~dg.AutomationCondition.any_deps_missing()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)
