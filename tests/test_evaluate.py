"""The evaluation protocol on a small home: splits as the thesis did, reports per demonstration."""

import numpy as np
import pandas as pd

from skillbank.evaluation.recognition import CATEGORIES, bootstrap_interval, classification, protocol
from skillbank.learning.augment import AugmentConfig
from skillbank.learning.recognition import RecognitionConfig
from skillbank.sim.skills import SKILLS


def test_categories_cover_every_skill_once():
    listed = [s for skills in CATEGORIES.values() for s in skills]
    assert sorted(listed) == sorted(SKILLS)


def test_split_and_classification_on_a_small_catalogue():
    # long: one small catalogue built and every protocol checked on it
    catalogue = pd.DataFrame(
        [
            {
                "recording_id": f"x-expert-{s}-0{i}",
                "kind": "skill",
                "label": s,
                "role": "library",
                "demonstrator": "expert",
                "sha256": f"{s}{i}",
            }
            for s in ("line_py", "circle_ccw", "z_mirrored")
            for i in (1, 2)
        ]
        + [
            {
                "recording_id": "x-novice-circle_ccw-01",
                "kind": "skill",
                "label": "circle_ccw",
                "role": "demo",
                "demonstrator": "novice",
                "sha256": "n",
            },
            {
                "recording_id": "x-novice-task-01",
                "kind": "task",
                "label": "t",
                "role": "demo",
                "demonstrator": "novice",
                "sha256": "t",
            },
        ]
    )
    catalogue = pd.concat(
        [
            catalogue,
            pd.DataFrame(
                [  # another plan's expert and non-expert: only ever tested on
                    {
                        "recording_id": "h-expert_2-line_py-01",
                        "kind": "skill",
                        "label": "line_py",
                        "role": "library",
                        "demonstrator": "expert_2",
                        "sha256": "h1",
                    },
                    {
                        "recording_id": "h-operator_4-z_mirrored-01",
                        "kind": "skill",
                        "label": "z_mirrored",
                        "role": "demo",
                        "demonstrator": "operator_4",
                        "sha256": "h2",
                    },
                ]
            ).assign(split="heldout"),
        ],
        ignore_index=True,
    ).fillna({"split": "dev"})
    first, tests = protocol(catalogue)
    assert sorted(first["recording_id"]) == [f"x-expert-{s}-01" for s in ("circle_ccw", "line_py", "z_mirrored")]
    sets = {(sp, group): sorted(t["recording_id"]) for sp, group, t in tests}
    assert sets == {
        ("dev", "expert held-out"): [f"x-expert-{s}-02" for s in ("circle_ccw", "line_py", "z_mirrored")],
        ("dev", "non-expert"): ["x-novice-circle_ccw-01"],
        ("heldout", "expert held-out"): ["h-expert_2-line_py-01"],
        ("heldout", "non-expert"): ["h-operator_4-z_mirrored-01"],
    }

    import numpy as np

    from skillbank.learning.preprocess import resample
    from skillbank.sim.skills import nominal_path

    rng = np.random.default_rng(0)
    tables = {}
    for rid, skill in zip(catalogue["recording_id"], catalogue["label"]):
        if skill in SKILLS:
            path = resample(np.vstack([nominal_path(skill)[:1], nominal_path(skill)]), 300) + rng.normal(
                0, 0.002, (300, 3)
            )
            tables[rid] = pd.DataFrame({"t": np.arange(300) / 100, "x": path[:, 0], "y": path[:, 1], "z": path[:, 2]})
    report, model = classification(
        catalogue, tables, RecognitionConfig(num_kernels=840), AugmentConfig(per_template=20)
    )
    thesis, library = (
        report[report["protocol"] == "one template per skill"],
        report[report["protocol"] == "every template"],
    )
    assert set(zip(thesis["split"], thesis["group"])) == set(sets) and len(thesis) == 6
    assert thesis[thesis["group"] == "expert held-out"]["correct"].all()
    # the whole dev library as in production: its own recordings are never tested
    assert sorted(library["recording_id"]) == [
        "h-expert_2-line_py-01",
        "h-operator_4-z_mirrored-01",
        "x-novice-circle_ccw-01",
    ]


def test_bootstrap_interval_holds_the_figure_and_narrows_with_more_data():
    rng = np.random.default_rng(1)
    small, large = rng.random(20) < 0.8, rng.random(2000) < 0.8
    lo, hi = bootstrap_interval(small)
    assert lo <= small.mean() <= hi and 0 <= lo < hi <= 1
    lo_large, hi_large = bootstrap_interval(large)
    assert hi_large - lo_large < (hi - lo) / 4 and lo_large <= 0.8 <= hi_large
    assert bootstrap_interval(small) == (lo, hi)  # seeded: a report is the same every time
    assert all(np.isnan(bootstrap_interval([])))


def test_headline_markdown_puts_dev_and_heldout_side_by_side():
    from skillbank.evaluation.headline import headline_figures, headline_markdown

    classification = pd.DataFrame(
        {
            "protocol": "every template",
            "split": ["dev", "dev", "heldout", "heldout"],
            "group": "non-expert",
            "correct": [True, False, True, True],
        }
    )
    empty = pd.DataFrame()
    table = headline_figures(classification, empty, empty, empty)
    assert list(table["split"]) == ["dev", "heldout"] and list(table["value"]) == [0.5, 1.0]
    text = headline_markdown(table)
    row = [line for line in text.splitlines() if "non-expert" in line]
    assert len(row) == 1 and "50.0 %" in row[0] and "100.0 %" in row[0] and "(n=2)" in row[0]


def test_boundaries_next_to_short_skills_are_counted_and_matched_within_the_tolerance():
    from skillbank.evaluation.headline import short_skill_boundaries

    truth = pd.DataFrame(
        {
            "parameter": "true boundaries",
            "recording_id": "t1",
            "segment": [0, 1, 2],
            "start_s": [0.0, 2.5, 10.0],
            "end_s": [2.5, 10.0, 18.0],
        }
    )  # a 2.5 s skill, then two long ones
    accuracy = pd.DataFrame(
        [
            {
                "split": "heldout",
                "recording_id": "t1",
                "kind": "task",
                "tolerance_s": 1.0,
                "true_change_points_s": np.array([2.5, 10.0]),
                "change_points_s": np.array([3.2, 12.0]),
            }
        ]
    )
    found = short_skill_boundaries(accuracy, truth)
    assert list(found["boundary_s"]) == [2.5] and list(found["found"]) == [True]  # 10.0 has no short neighbour
    accuracy.at[0, "change_points_s"] = np.array([4.0])
    assert not short_skill_boundaries(accuracy, truth)["found"].any()
