"""Checks that guard the lake's tables. Per-recording checks look at every partition of the
run and name the ones that fail; a failing blocking check stops the assets downstream."""

import dagster as dg
import numpy as np
import pandas as pd


def empty_table(columns: tuple[str, ...]) -> pd.DataFrame:
    """The table of a recording that gave no data: the columns, no rows."""
    return pd.DataFrame({c: pd.Series(dtype="float64") for c in columns}).astype({"recording_id": "str"})


def table_check_specs(asset: str, required: tuple[str, ...]) -> list[dg.AssetCheckSpec]:
    return [
        dg.AssetCheckSpec(
            "expected_columns", asset=asset, blocking=True, description=f"columns {', '.join(required)} are present"
        ),
        dg.AssetCheckSpec(
            "no_nan", asset=asset, blocking=True, description="no NaN or infinite value in a numeric column"
        ),
        dg.AssetCheckSpec("monotonic_time", asset=asset, blocking=True, description="t strictly increases"),
        dg.AssetCheckSpec(
            "readable",
            asset=asset,
            blocking=False,
            description="every recording of the run gave data (a WARN names those that did not)",
        ),
    ]


def table_checks(
    tables: dict[str, pd.DataFrame], required: tuple[str, ...], errors: dict[str, str]
) -> list[dg.AssetCheckResult]:
    missing = {
        k: sorted(set(required) - set(t.columns)) for k, t in tables.items() if not set(required) <= set(t.columns)
    }
    nan = {}
    for key, table in tables.items():
        numeric = table.select_dtypes(include="number").to_numpy(dtype=float)
        if numeric.size and not np.isfinite(numeric).all():
            nan[key] = int((~np.isfinite(numeric)).sum())
    unsorted = [k for k, t in tables.items() if "t" in t and len(t) > 1 and not (np.diff(t["t"].to_numpy()) > 0).all()]

    def result(name, failures, **extra):
        shown = dict(list(failures.items())[:20]) if isinstance(failures, dict) else failures[:20]
        return dg.AssetCheckResult(
            check_name=name, passed=not failures, metadata={"failing": dg.MetadataValue.json(shown), **extra}
        )

    return [
        result("expected_columns", missing),
        result("no_nan", nan),
        result("monotonic_time", unsorted),
        dg.AssetCheckResult(
            check_name="readable",
            passed=not errors,
            severity=dg.AssetCheckSeverity.WARN,
            metadata={"failing": dg.MetadataValue.json(dict(list(errors.items())[:20])), "recordings": len(tables)},
        ),
    ]
