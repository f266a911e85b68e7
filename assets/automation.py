"""When the library-wide assets rebuild: after their upstream changed and settled.

Not ``eager()``: on an asset that reads every partition it never fires while any
recording lacks an upstream partition (DAGSTER_NOTES, section 4). Waiting until no
upstream run is in progress makes one rebuild out of a batch that lands in steps.
"""

import dagster as dg

after_upstream = (
    dg.AutomationCondition.any_deps_updated().since_last_handled()
    & ~dg.AutomationCondition.any_deps_in_progress()
    & ~dg.AutomationCondition.in_progress()
)
