"""The evaluation protocol on a small home: splits as the thesis did, reports per demonstration."""

import pandas as pd

from skillbank.augment import AugmentConfig
from skillbank.evaluate import CATEGORIES, classification, split
from skillbank.recognition import RecognitionConfig
from skillbank.sim.skills import SKILLS


def test_categories_cover_every_skill_once():
    listed = [s for skills in CATEGORIES.values() for s in skills]
    assert sorted(listed) == sorted(SKILLS)


def test_split_and_classification_on_a_small_catalogue():
    catalogue = pd.DataFrame([
        {"recording_id": f"x-expert-{s}-0{i}", "kind": "skill", "label": s, "role": "library", "demonstrator": "expert", "sha256": f"{s}{i}"}
        for s in ("line_py", "circle_ccw", "z_mirrored") for i in (1, 2)
    ] + [{"recording_id": "x-novice-circle_ccw-01", "kind": "skill", "label": "circle_ccw", "role": "demo", "demonstrator": "novice", "sha256": "n"},
         {"recording_id": "x-novice-task-01", "kind": "task", "label": "t", "role": "demo", "demonstrator": "novice", "sha256": "t"}])
    first, held_out, novices = split(catalogue)
    assert sorted(first["recording_id"]) == [f"x-expert-{s}-01" for s in ("circle_ccw", "line_py", "z_mirrored")]
    assert sorted(held_out["recording_id"]) == [f"x-expert-{s}-02" for s in ("circle_ccw", "line_py", "z_mirrored")]
    assert list(novices["recording_id"]) == ["x-novice-circle_ccw-01"]

    import numpy as np

    from skillbank.sim.skills import nominal_path
    from skillbank.preprocess import resample

    rng = np.random.default_rng(0)
    tables = {}
    for rid, skill in zip(catalogue["recording_id"], catalogue["label"]):
        if skill in SKILLS:
            path = resample(np.vstack([nominal_path(skill)[:1], nominal_path(skill)]), 300) + rng.normal(0, 0.002, (300, 3))
            tables[rid] = pd.DataFrame({"t": np.arange(300) / 100, "x": path[:, 0], "y": path[:, 1], "z": path[:, 2]})
    report, model = classification(catalogue, tables, RecognitionConfig(num_kernels=840), AugmentConfig(per_template=20))
    assert set(report["group"]) == {"expert held-out", "non-expert"} and len(report) == 4
    assert report[report["group"] == "expert held-out"]["correct"].all()
