"""A library series: where and how big a skill is drawn do not matter, its shape does."""

import numpy as np
import pandas as pd

from skillbank.learning.library import pieces_as_library_series, to_library_series


def _table(xyz):
    return pd.DataFrame({"t": np.arange(len(xyz)) / 100, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]})


def test_centre_and_svd_ignore_position_and_size_none_keeps_them():
    u = np.linspace(0, 1, 300)
    circle = np.column_stack([0.1 * np.cos(2 * np.pi * u), 0.1 * np.sin(2 * np.pi * u), 0.01 * u])
    elsewhere_bigger = 2.5 * circle + [0.5, -0.2, 0.3]
    for alignment in ("centre", "svd"):
        a, b = (to_library_series(_table(s), 200, alignment) for s in (circle, elsewhere_bigger))
        np.testing.assert_allclose(a, b, atol=1e-9)
        assert np.isclose(np.sqrt(np.mean(np.sum(a**2, axis=1))), 1.0)  # unit RMS distance from the centre
    a, b = (to_library_series(_table(s), 200, "none") for s in (circle, elsewhere_bigger))
    assert not np.allclose(a, b)
    # the shape's proportions stay: one factor for every channel
    squashed = circle * [1.0, 0.5, 1.0]
    assert not np.allclose(
        to_library_series(_table(squashed), 200, "centre"), to_library_series(_table(circle), 200, "centre")
    )


def test_pieces_are_the_library_series_of_each_piece_bit_for_bit():
    rng = np.random.default_rng(3)
    xyz = np.cumsum(rng.normal(size=(400, 3)), axis=0)
    spans = [(0, 400), (10, 60), (100, 150), (37, 87), (5, 9), (200, 399), (0, 50)]  # lengths repeat: one spline each
    for alignment in ("centre", "svd", "none"):
        pieces = pieces_as_library_series(xyz, spans, 120, alignment)
        for (a, b), piece in zip(spans, pieces):
            one = to_library_series(pd.DataFrame(xyz[a:b], columns=["x", "y", "z"]), 120, alignment)
            assert np.array_equal(piece, one), (alignment, a, b)
