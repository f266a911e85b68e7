"""When assets rebuild, declared on each asset (declarative automation).

after_upstream  the library, training set and models: after their upstream changed and
                settled. Not ``eager()``: on an asset that reads every partition it never
                fires while any recording lacks an upstream partition (DAGSTER_NOTES,
                section 4). Waiting until no upstream run is in progress makes one rebuild
                out of a batch that lands in steps.
nightly         at 02:00 (UTC), only if an upstream changed since the last time: the
                reports (each refits its own models, minutes on a lab's library, so not on
                every decision), and a second chance for the models if a change was missed.
where_decided   the annotation assets of the recordings people decided on.
"""

import dagster as dg

after_upstream = (
    dg.AutomationCondition.any_deps_updated().since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)

NIGHTLY_CRON = "0 2 * * *"
nightly = (
    dg.AutomationCondition.cron_tick_passed(NIGHTLY_CRON).since_last_handled()
    & dg.AutomationCondition.any_deps_match(dg.AutomationCondition.newly_updated()).since_last_handled()
    & ~dg.AutomationCondition.in_progress()
)
retrain = after_upstream | nightly  # the library, the training set and the models

# Per-recording assets that exist only where a person decided: refreshed when an upstream
# partition changes (a re-trained model's proposals), never created where one is missing.
where_decided = (
    dg.AutomationCondition.any_deps_match(dg.AutomationCondition.newly_updated()).since_last_handled()
    & ~dg.AutomationCondition.any_deps_missing()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)
