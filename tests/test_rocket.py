"""Detach-ROCKET, SFD, novelty and the model store on small data the tests make."""

import json

import numpy as np
import pytest

from skillbank.learning.augment import AugmentConfig, augment_template
from skillbank.learning.model_store import ModelError, load_model, save_model
from skillbank.learning.novelty import NoveltyDetector
from skillbank.learning.preprocess import resample
from skillbank.learning.rocket import minirocket
from skillbank.learning.rocket.detach import ALPHAS, DetachRocketClassifier, _standardise, _standardise_by_feature
from skillbank.learning.rocket.sfd import (
    _compact,
    _least_important,
    _ranking,
    centred_covariance,
    centred_gram,
    loocv_alpha,
    loocv_alpha_primal,
    ridge_classifier_cv,
    ridge_targets,
    sfd,
)
from skillbank.learning.rocket.transforms import make_transform
from skillbank.sim.skills import nominal_path

SKILLS = ["line_py", "circle_ccw", "z_mirrored", "updown_y"]


def _demonstration(skill: str, rng, length=200):
    """A nominal path, jittered like a person would, centred, at the library length."""
    path = nominal_path(skill)
    path = path @ np.array([[1, 0.05 * rng.normal(), 0], [0.05 * rng.normal(), 1, 0], [0, 0, 1]])
    series = resample(np.vstack([path[:1], path]), length) + rng.normal(0, 0.002, (length, 3))
    return series - series.mean(axis=0)


@pytest.fixture(scope="module")
def dataset():
    rng = np.random.default_rng(0)
    X, y, groups = [], [], []
    for skill in SKILLS:
        for template in range(2):
            base = _demonstration(skill, rng)
            for _, series in augment_template(base, f"{skill}-{template}", AugmentConfig(per_template=15)):
                X.append(series.T), y.append(skill), groups.append(f"{skill}-{template}")
    test = [(_demonstration(s, rng).T, s) for s in SKILLS for _ in range(3)]
    return np.array(X), np.array(y), np.array(groups), np.array([t for t, _ in test]), np.array([s for _, s in test])


@pytest.fixture(scope="module")
def fitted(dataset):
    X, y, groups, _, _ = dataset
    return DetachRocketClassifier(num_kernels=840, random_state=1).fit(X, y, groups=groups)


def test_estimator_recognises_new_demonstrations(fitted, dataset):
    X, y, groups, X_test, y_test = dataset
    assert set(fitted.classes_) == set(SKILLS)
    assert (fitted.predict(X_test) == y_test).mean() >= 0.9
    assert fitted.n_kept_ < 0.5 * fitted.sfd_.n_active[0]  # detachment pruned
    assert fitted.decision_function(X_test).shape == (len(X_test), len(SKILLS))
    for s in range(len(fitted.sfd_.n_active)):
        assert fitted.sfd_.mask(s).sum() == fitted.sfd_.n_active[s]


def test_same_seed_same_model(fitted, dataset):
    X, y, groups, X_test, _ = dataset
    again = DetachRocketClassifier(num_kernels=840, random_state=1).fit(X, y, groups=groups)
    np.testing.assert_array_equal(again.feature_mask_, fitted.feature_mask_)
    np.testing.assert_array_equal(again.decision_function(X_test), fitted.decision_function(X_test))


def test_our_minirocket_kernel_gives_sktimes_features_bit_for_bit(dataset):
    X = dataset[0][:24]
    rng = np.random.default_rng(5)
    panel = np.concatenate([X, rng.normal(0, 0.1, X.shape)])  # real-looking and random series
    for channels in (1, 3):
        parameters = make_transform("minirocket", 840, 2, 1).fit(panel[:, :channels]).parameters
        reference = minirocket.reference_transform(panel[:, :channels], parameters)
        np.testing.assert_array_equal(minirocket.transform(panel[:, :channels], parameters, n_jobs=2), reference)
        by_feature = minirocket.transform(panel[:, :channels], parameters, n_jobs=2, order="F")  # the fit's layout
        assert by_feature.flags.f_contiguous
        np.testing.assert_array_equal(by_feature, reference)
        wanted = rng.random(reference.shape[1]) < 0.02
        some = minirocket.transform(panel[:, :channels], parameters, wanted)
        np.testing.assert_array_equal(some[:, wanted], reference[:, wanted])
        assert not some[:, ~wanted].any()
    with pytest.raises(ValueError, match="too short for dilation"):
        minirocket.transform(panel[:, :, :40], parameters)


def test_without_a_compiler_sktimes_kernel_gives_the_features(dataset, tmp_path, monkeypatch):
    monkeypatch.setenv("SKILLBANK_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler")
    minirocket._kernel.cache_clear()
    try:
        X = dataset[0][:6]
        parameters = make_transform("minirocket", 840, 2, 1).fit(X).parameters
        with pytest.warns(UserWarning, match="no C compiler"):
            out = minirocket.transform(X, parameters)
        np.testing.assert_array_equal(out, minirocket.reference_transform(X, parameters))
    finally:
        minirocket._kernel.cache_clear()


@pytest.mark.parametrize("classes, seed", [(2, 0), (4, 1), (6, 2)])
def test_loocv_alpha_is_scikit_learns_choice(classes, seed):
    from sklearn.linear_model import RidgeClassifierCV

    rng = np.random.default_rng(seed)
    n, p = 90, 400
    y = rng.integers(0, classes, n)
    X = rng.normal(size=(n, p)) + 0.3 * seed * y[:, None] * (rng.random(p) < 0.05)
    X = (X - X.mean(axis=0)) / X.std(axis=0)
    expected = RidgeClassifierCV(alphas=ALPHAS).fit(X, y).alpha_
    assert loocv_alpha(centred_gram(X), ridge_targets(y, classes), ALPHAS) == expected


@pytest.mark.parametrize("classes, seed", [(2, 0), (4, 1), (6, 2)])
def test_loocv_alpha_from_the_covariance_is_scikit_learns_choice_for_more_samples_than_features(classes, seed):
    from sklearn.linear_model import RidgeClassifierCV

    rng = np.random.default_rng(seed)
    n, p = 400, 60
    y = rng.integers(0, classes, n)
    X = rng.normal(size=(n, p)) + 0.3 * (seed + 1) * y[:, None] * (rng.random(p) < 0.2)
    X = (X - X.mean(axis=0)) / X.std(axis=0)
    expected = RidgeClassifierCV(alphas=ALPHAS).fit(X, y).alpha_
    targets = ridge_targets(y, classes)
    assert loocv_alpha_primal(X, centred_covariance(X), targets, ALPHAS, block=64) == expected
    assert loocv_alpha(centred_gram(X), targets, ALPHAS) == expected


@pytest.mark.parametrize("n, p, classes, seed", [(90, 400, 2, 0), (90, 400, 5, 1), (400, 60, 2, 2), (400, 60, 4, 3)])
def test_ridge_classifier_cv_is_scikit_learns(n, p, classes, seed):
    from sklearn.linear_model import RidgeClassifierCV

    rng = np.random.default_rng(seed)
    y = rng.integers(0, classes, n)
    X = rng.normal(size=(n, p)) + 0.4 * y[:, None] * (rng.random(p) < 0.1)
    X = (X - X.mean(axis=0)) / X.std(axis=0)
    expected = RidgeClassifierCV(alphas=ALPHAS).fit(X, y)
    alpha, coef, intercept = ridge_classifier_cv(X, y, classes, ALPHAS)
    assert alpha == expected.alpha_
    np.testing.assert_allclose(coef, np.atleast_2d(expected.coef_), rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(intercept, np.atleast_1d(expected.intercept_), rtol=1e-7, atol=1e-10)


def test_fast_fit_is_the_naive_fit_with_more_series_than_features(dataset):
    rng = np.random.default_rng(1)
    X, y, groups = [], [], []
    for skill in SKILLS:
        for template in range(2):
            for _, series in augment_template(
                _demonstration(skill, rng), f"{skill}-{template}", AugmentConfig(per_template=40)
            ):
                X.append(series.T), y.append(skill), groups.append(f"{skill}-{template}")
    X, y, X_test = np.array(X), np.array(y), dataset[3]
    fits = [
        DetachRocketClassifier(num_kernels=84, random_state=1, implementation=implementation).fit(X, y, groups=groups)
        for implementation in ("naive", "fast")
    ]
    assert fits[0].sfd_.n_active[0] < len(X) // 2  # fewer features than training series: the primal at once
    assert fits[0].full_alpha_ == fits[1].full_alpha_
    np.testing.assert_array_equal(fits[0].feature_mask_, fits[1].feature_mask_)
    np.testing.assert_array_equal(fits[0].sfd_.accuracy, fits[1].sfd_.accuracy)
    np.testing.assert_allclose(
        fits[0].decision_function(X_test), fits[1].decision_function(X_test), rtol=1e-12, atol=1e-12
    )


def test_fast_fit_is_the_naive_fit(fitted, dataset):
    X, y, groups, X_test, _ = dataset
    naive = DetachRocketClassifier(num_kernels=840, random_state=1, implementation="naive").fit(X, y, groups=groups)
    assert naive.full_alpha_ == fitted.full_alpha_
    np.testing.assert_array_equal(naive.feature_mask_, fitted.feature_mask_)
    np.testing.assert_array_equal(naive.sfd_.accuracy, fitted.sfd_.accuracy)
    np.testing.assert_allclose(
        naive.decision_function(X_test), fitted.decision_function(X_test), rtol=1e-12, atol=1e-12
    )


def test_fast_sfd_gives_exactly_the_naive_masks(fitted, dataset):
    X, y, _, _, _ = dataset
    F = fitted._features(X)
    F = (F - F.mean(axis=0)) / np.where(F.std(axis=0) > 0, F.std(axis=0), 1)
    codes = np.unique(y, return_inverse=True)[1]
    rng = np.random.default_rng(3)
    val = rng.random(len(F)) < 0.25
    naive = sfd(F[~val], codes[~val], F[val], codes[val], alpha=1.0, method="naive")
    fast = sfd(F[~val], codes[~val], F[val], codes[val], alpha=1.0, method="fast")
    np.testing.assert_array_equal(fast.drop_step, naive.drop_step)
    np.testing.assert_array_equal(fast.accuracy, naive.accuracy)
    assert fast.selected == naive.selected


@pytest.mark.parametrize("classes, alpha", [(2, 1.0), (5, 0.01), (3, 100.0)])
def test_fast_sfd_matches_naive_for_binary_and_extreme_alphas(classes, alpha):
    rng = np.random.default_rng(classes)
    n, p = 160, 600
    y = rng.integers(0, classes, n)
    X = rng.normal(size=(n, p))
    X[:, :10] += y[:, None]
    X[:, 10:20] = X[:, :10] + 1e-3 * rng.normal(size=(n, 10))  # near-duplicates, like MINIROCKET's
    X = (X - X.mean(axis=0)) / X.std(axis=0)
    val = rng.random(n) < 0.3
    naive = sfd(X[~val], y[~val], X[val], y[val], alpha=alpha, method="naive")
    fast = sfd(X[~val], y[~val], X[val], y[val], alpha=alpha, method="fast")
    np.testing.assert_array_equal(fast.drop_step, naive.drop_step)
    np.testing.assert_array_equal(fast.accuracy, naive.accuracy)


def test_fast_sfd_in_its_own_layout_and_work_space_gives_the_same_curve(fitted, dataset):
    """The estimator's features a feature per row (Fortran order), standardised a block
    of features at a time and overwritten by SFD: the naive curve, and the naive
    standardisation up to round-off."""
    X, y, _, _, _ = dataset
    F = fitted._features(X, order="F")
    codes = np.unique(y, return_inverse=True)[1]
    val = np.random.default_rng(4).random(len(F)) < 0.25
    train, held = np.flatnonzero(~val), np.flatnonzero(val)
    Ft, Fv = _standardise_by_feature(np.asfortranarray(F[np.concatenate([train, held])]), len(train), block=7)
    assert Ft.flags.f_contiguous and Fv.flags.f_contiguous
    naive_t, naive_v = _standardise(F[train], F[held])
    np.testing.assert_allclose(Ft, naive_t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Fv, naive_v, rtol=0, atol=1e-12)
    naive = sfd(naive_t, codes[train], naive_v, codes[held], alpha=1.0, method="naive")
    fast = sfd(Ft, codes[train], Fv, codes[held], alpha=1.0, method="fast", overwrite=True)
    np.testing.assert_array_equal(fast.drop_step, naive.drop_step)
    np.testing.assert_array_equal(fast.accuracy, naive.accuracy)


def test_the_least_important_are_the_first_of_the_ranking_and_rows_compact_in_place():
    rng = np.random.default_rng(6)
    for _ in range(300):
        p = int(rng.integers(2, 50))
        coef = rng.integers(0, 4, size=(p, 2)) * rng.choice([1.0, 0.5], size=(p, 1))  # many ties
        n = int(rng.integers(1, p))
        np.testing.assert_array_equal(_least_important(coef, n), np.sort(_ranking(coef)[:n]))
    A = np.arange(40.0).reshape(10, 4)
    live = rng.random(10) < 0.5
    expected = A[live]
    moved = _compact(A, live)
    assert np.shares_memory(moved, A)
    np.testing.assert_array_equal(moved, expected)


def test_novelty_detector_scores_far_from_every_skill_as_new():
    rng = np.random.default_rng(0)
    centres = rng.normal(0, 5, (4, 6))
    known = np.vstack([c + rng.normal(0, 0.3, (30 + 5 * i, 6)) for i, c in enumerate(centres)])
    labels = np.repeat(np.arange(4), [30, 35, 40, 45])
    detector = NoveltyDetector().fit(known, labels)
    assert detector.n_neighbors_ == 15  # half the samples of the smallest template (here each skill is one)
    inside = centres + rng.normal(0, 0.3, centres.shape)
    outside = rng.normal(0, 5, (20, 6)) + 30.0
    assert (
        np.all(detector.score(inside) < 1.3) and detector.is_novel(inside).sum() <= 1
    )  # the calibrated threshold flags ~5 %
    assert np.all(detector.score(outside) > 3.0) and detector.is_novel(outside).all()
    assert NoveltyDetector(threshold=1e9).fit(known, labels).is_novel(outside).sum() == 0  # the threshold is the knob


def test_saved_model_round_trips_and_damage_is_refused(fitted, dataset, tmp_path):
    X_test = dataset[3]
    save_model(tmp_path, "clf", "v1", fitted.to_arrays(), {"transform": "minirocket"})
    save_model(tmp_path, "clf", "v0", fitted.to_arrays(), {}, current=False)  # stored, not current
    arrays, manifest = load_model(tmp_path, "clf")
    loaded = DetachRocketClassifier.from_arrays(arrays)
    np.testing.assert_array_equal(loaded.decision_function(X_test), fitted.decision_function(X_test))
    assert list(loaded.predict(X_test)) == list(fitted.predict(X_test))
    assert manifest["libraries"]["scikit-learn"] and manifest["version"] == "v1"

    npz = tmp_path / "clf" / "v1.npz"
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0xFF
    npz.write_bytes(bytes(data))
    with pytest.raises(ModelError, match="does not match its manifest's SHA-256"):
        load_model(tmp_path, "clf")

    save_model(tmp_path, "clf", "v2", fitted.to_arrays(), {})
    manifest_path = tmp_path / "clf" / "v2.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["libraries"]["scikit-learn"] = "0.24.2"
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(ModelError, match=r"made with scikit-learn 0.24.2 \(here .*re-train"):
        load_model(tmp_path, "clf")
    with pytest.raises(ModelError, match="no other model in"):
        load_model(tmp_path, "other")


def test_a_pickle_in_the_arrays_is_never_loaded(tmp_path):
    import hashlib
    import io

    buffer = io.BytesIO()
    np.savez(buffer, evil=np.array([object()], dtype=object))
    save_model(tmp_path, "m", "v", {"ok": np.zeros(2)}, {})
    (tmp_path / "m" / "v.npz").write_bytes(buffer.getvalue())
    manifest = json.loads((tmp_path / "m" / "v.json").read_text())
    manifest["sha256"] = hashlib.sha256(buffer.getvalue()).hexdigest()  # a consistent forgery
    (tmp_path / "m" / "v.json").write_text(json.dumps(manifest))
    with pytest.raises(ModelError, match="holds something other than plain arrays"):
        load_model(tmp_path, "m")
    with pytest.raises(ModelError, match="is not a model version"):
        load_model(tmp_path, "m", "../../etc")


def test_sfd_never_keeps_fewer_features_than_its_floor():
    rng = np.random.default_rng(7)
    n, p = 200, 400
    y = rng.integers(0, 3, n)
    X = rng.normal(size=(n, p))
    X[:, :5] += 10 * y[:, None]  # five features separate the classes: accuracy stays at its best to the end
    X = (X - X.mean(axis=0)) / X.std(axis=0)
    val = rng.random(n) < 0.3
    free = sfd(X[~val], y[~val], X[val], y[val], alpha=1.0, trade_off=0.1)
    floored = sfd(X[~val], y[~val], X[val], y[val], alpha=1.0, trade_off=0.1, min_active=100)
    assert free.n_active[free.selected] < 100 <= floored.n_active[floored.selected]
    q = 1 - floored.n_active / floored.n_active[0]
    eligible = np.flatnonzero(floored.n_active >= 100)
    assert (
        floored.selected == eligible[np.argmax((floored.accuracy + 0.1 * q)[eligible])]
    )  # the best step above the floor
    assert floored.step_for(0.1, 100) == floored.selected and floored.step_for(0.1) == free.selected


def test_detachment_is_validated_on_the_series_the_caller_gives(dataset):
    """With ``validation``, SFD's curve is measured on the caller's series for the held-out
    templates (one per skill), not on their training augmentations."""
    X, y, groups, _, _ = dataset
    asked = []

    def validation(held):
        asked.append(sorted(held))
        mine = np.isin(groups, held)
        flipped = X[mine][:, :, ::-1]  # played backwards: most are read as another skill
        return flipped, y[mine]

    clf = DetachRocketClassifier(num_kernels=840, random_state=1).fit(X, y, groups=groups, validation=validation)
    plain = DetachRocketClassifier(num_kernels=840, random_state=1).fit(X, y, groups=groups)
    assert len(asked) == 1 and len(asked[0]) == len(SKILLS)
    assert {g.rsplit("-", 1)[0] for g in asked[0]} == set(SKILLS)  # one template of each skill
    assert clf.sfd_.accuracy[0] < plain.sfd_.accuracy[0]  # the curve is the caller's series'


def test_the_features_kept_at_the_fit_are_those_of_the_series_fitted_on(dataset):
    X, y, groups = dataset[:3]
    for transform in ("minirocket", "rocket"):
        clf = DetachRocketClassifier(transform, num_kernels=840, random_state=3).fit(X, y, groups=groups)
        np.testing.assert_array_equal(clf.training_kept_, clf.kept_features(X))
