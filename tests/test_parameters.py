"""Each setting is written once, on its domain dataclass: the Dagster run config is made from
it, so the two cannot differ, and a run config reaches the code as the dataclass."""

import dataclasses

import dagster as dg
import pytest

from assets.library import AugmentParams, LibraryParams
from assets.preprocess import PreprocessParams
from assets.recognition import RecognitionParams
from assets.segmentation import SegmentParams
from skillbank.learning.augment import AugmentConfig
from skillbank.learning.library import LibraryConfig
from skillbank.learning.preprocess import PreprocessConfig
from skillbank.learning.recognition import RecognitionConfig
from skillbank.parameters import parameter_table, parameters, setting
from skillbank.segmentation.change_points import SegmentConfig

CONFIGS = [
    (PreprocessParams, PreprocessConfig),
    (LibraryParams, LibraryConfig),
    (AugmentParams, AugmentConfig),
    (RecognitionParams, RecognitionConfig),
    (SegmentParams, SegmentConfig),
]


@pytest.mark.parametrize("params, domain", CONFIGS, ids=lambda c: c.__name__)
def test_the_run_config_has_the_domain_settings_with_their_defaults_and_descriptions(params, domain):
    documented = {p.name: p for p in parameters(domain)}
    fields = params.model_fields
    assert set(fields) - {"calibrated"} == set(documented) - {
        "channels"
    }  # library channels: from the import, said in assets/library.py
    for name, field in fields.items():
        if name in documented:
            default = documented[name].default
            assert field.default == (list(default) if isinstance(default, tuple) else default), name
            assert field.description.startswith(documented[name].description), name
    assert params().to_domain() == domain()


def test_a_run_config_arrives_as_the_domain_dataclass_tuples_included():
    seen = []

    @dg.asset
    def cut(config: SegmentParams):
        seen.append(config.to_domain())

    run_config = {
        "ops": {
            "cut": {
                "config": {
                    "calibrated": False,
                    "penalty_s": None,
                    "min_size_s": 1.5,
                    "skill_duration_factor": [3.0, 1.25],
                }
            }
        }
    }
    assert dg.materialize([cut], run_config=run_config).success
    assert seen == [SegmentConfig(penalty_s=None, min_size_s=1.5, skill_duration_factor=(3.0, 1.25))]
    with pytest.raises(dg.DagsterInvalidConfigError):
        dg.materialize([cut], run_config={"ops": {"cut": {"config": {"min_size_s": "two"}}}})


def test_a_setting_without_a_description_is_refused_and_tables_show_units():
    @dataclasses.dataclass(frozen=True)
    class Bare:
        window_s: float = setting(0.5, "how long | a window lasts", "s")
        count: int = 3

    with pytest.raises(TypeError, match="Bare.count has no description"):
        parameters(Bare)
    table = parameter_table(Bare, exclude=["count"]).splitlines()
    assert table[2] == "| `window_s` | `0.5` | s | how long \\| a window lasts |"
    with pytest.raises(ValueError, match="no field"):
        parameters(Bare, exclude=["windows"])
