"""The eleven skills of the thesis as nominal paths."""

import numpy as np
import pytest

from skillbank.sim.skills import SKILLS, distance_to_path, nominal_path, skill_strokes

THESIS_SKILLS = [
    "line_py",
    "line_ny",
    "line_px",
    "diagonal_pxpy",
    "circle_ccw",
    "circle_cw",
    "semicircle_ccw",
    "s_shape",
    "z_mirrored",
    "updown_y",
    "updown_z",
]


def test_the_eleven_skills_are_there_at_table_top_size():
    assert list(SKILLS) == THESIS_SKILLS
    for name in SKILLS:
        path = nominal_path(name)
        extent = path.max(axis=0) - path.min(axis=0)
        assert 0.1 <= extent.max() <= 0.5, name  # tens of centimetres
        np.testing.assert_allclose(path[0], 0.0, atol=1e-12)


@pytest.mark.parametrize("name, end", [("line_py", [0, 0.3, 0]), ("line_ny", [0, -0.3, 0]), ("line_px", [0.25, 0, 0])])
def test_lines_go_where_their_names_say(name, end):
    np.testing.assert_allclose(nominal_path(name)[-1], end, atol=1e-12)


def test_circles_close_and_turn_the_named_way():
    for name, sign in (("circle_ccw", 1), ("circle_cw", -1)):
        path = nominal_path(name)[:, :2]
        np.testing.assert_allclose(path[0], path[-1], atol=1e-9)
        area = 0.5 * np.sum(path[:-1, 0] * path[1:, 1] - path[1:, 0] * path[:-1, 1])  # shoelace: > 0 is CCW
        assert np.sign(area) == sign
        assert abs(area) == pytest.approx(np.pi * 0.09**2, rel=1e-3)


def test_corners_are_separate_strokes_and_flowing_shapes_are_one():
    assert len(skill_strokes("z_mirrored")) == 3
    assert len(skill_strokes("updown_y")) == 4 and len(skill_strokes("updown_z")) == 4
    for name in ("circle_ccw", "circle_cw", "semicircle_ccw", "s_shape"):
        assert len(skill_strokes(name)) == 1


def test_updown_y_stays_on_the_table_and_updown_z_rises_from_it():
    flat, vertical = nominal_path("updown_y"), nominal_path("updown_z")
    assert np.ptp(flat[:, 2]) == 0 and np.ptp(flat[:, 0]) > 0.05
    assert np.ptp(vertical[:, 0]) == 0 and np.ptp(vertical[:, 2]) > 0.05


def test_s_shape_is_tangent_continuous():
    path = nominal_path("s_shape")
    d = np.diff(path, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    turn = np.degrees(np.arccos(np.clip((d[:-1] * d[1:]).sum(axis=1), -1, 1)))
    assert turn.max() < 2.0


def test_size_scales_the_path():
    np.testing.assert_allclose(nominal_path("z_mirrored", 0.4), 2 * nominal_path("z_mirrored", 0.2))


def test_distance_to_path():
    path = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    pts = np.array([[0.5, 0.2, 0], [2.0, 0, 0], [-1.0, 0, 0.0]])
    np.testing.assert_allclose(distance_to_path(pts, path), [0.2, 1.0, 1.0])


def test_the_figure_eight_is_one_flowing_stroke_outside_the_thesis_skills():
    from skillbank.sim.skills import KNOWN_SKILLS

    assert "figure_eight" in KNOWN_SKILLS and "figure_eight" not in SKILLS  # plans' "all" stays the eleven
    (stroke,) = skill_strokes("figure_eight")
    np.testing.assert_allclose(stroke[0], stroke[-1], atol=1e-9)  # it ends where it began, at the crossing
    area = 0.5 * np.sum(stroke[:-1, 0] * stroke[1:, 1] - stroke[1:, 0] * stroke[:-1, 1])
    assert area == pytest.approx(0.0, abs=1e-6)  # one loop each way
    assert stroke[:, 1].max() - stroke[:, 1].min() == pytest.approx(0.24, abs=1e-4)  # 240 points a loop
