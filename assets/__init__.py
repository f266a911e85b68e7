"""Software-defined assets, one module per stage. Each asset is a few lines that call
``skillbank``; the partitions definition lives in ``assets.partitions``."""

import warnings

import dagster as dg

# backfill_policy is beta in dagster 1.13 but is what batches recordings into few runs.
warnings.filterwarnings("ignore", message=".*backfill_policy.*", category=dg.BetaWarning)
