"""Our ROCKET and MULTIROCKET kernels give sktime's features bit for bit, and sktime's are
used where ours cannot be (no compiler, a failed check, shapes they leave to sktime)."""

import numpy as np
import pytest
from sktime.transformations.panel.rocket import MultiRocketMultivariate, Rocket

from skillbank.learning.rocket import compiled, multirocket, rocket
from skillbank.learning.rocket.detach import DetachRocketClassifier

# (series, channels, samples, normalise): univariate, multivariate, short, long and odd lengths
SHAPES = [(5, 1, 40, True), (6, 3, 61, True), (4, 2, 15, False), (3, 5, 23, True), (2, 3, 300, False), (3, 7, 12, True)]


def _panel(n, channels, length, seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, channels, length)).cumsum(axis=2) + rng.normal(0, 0.3, (n, channels, length))


def _sktime(fitted, X):
    return np.asarray(fitted.transform(X), dtype=np.float64)


@pytest.mark.parametrize("kind", ["rocket", "multirocket"])
@pytest.mark.parametrize("n, channels, length, normalise", SHAPES)
def test_our_features_are_sktimes_bit_for_bit(kind, n, channels, length, normalise):
    ours, transform, kernels, seed = {
        "rocket": (rocket, Rocket, 500, length),
        "multirocket": (multirocket, MultiRocketMultivariate, 336, length + 1),
    }[kind]
    X = _panel(n, channels, length, seed=seed)
    fitted = transform(num_kernels=kernels, normalise=normalise, random_state=3).fit(X)
    reference = _sktime(fitted, X)
    np.testing.assert_array_equal(ours.reference_transform(X, fitted), reference)
    for n_jobs in (1, 2):
        np.testing.assert_array_equal(ours.transform(X, fitted, n_jobs=n_jobs), reference)
    wanted = np.random.default_rng(1).random(reference.shape[1]) < 0.05
    some = ours.transform(X, fitted, wanted)
    np.testing.assert_array_equal(some[:, wanted], reference[:, wanted])
    assert not some[:, ~wanted].any()


def test_the_portable_paths_of_the_kernels_give_sktimes_features_too(tmp_path, monkeypatch):
    """The C kernels without their vector code (what a machine without AVX2 compiles), and
    MULTIROCKET's AVX2 code on a machine with AVX-512 (which uses its own otherwise)."""
    monkeypatch.setenv("SKILLBANK_CACHE_DIR", str(tmp_path))
    X = _panel(3, 3, 50, seed=2)
    fitted = Rocket(num_kernels=300, random_state=4).fit(X)
    kernel = compiled.bind(
        compiled.library(rocket.SOURCE, "test", defines=("ROCKET_SCALAR",)), rocket.FUNCTION, rocket.SIGNATURE
    )
    np.testing.assert_array_equal(
        rocket._run(kernel, rocket.prepared(X, True), fitted.kernels, None, 1), _sktime(fitted, X)
    )
    X = _panel(3, 3, 270, seed=2)  # several of the kernel's blocks of samples
    fitted = MultiRocketMultivariate(num_kernels=168, random_state=4).fit(X)
    for path in ("MULTIROCKET_SCALAR", "MULTIROCKET_AVX2"):
        lib = compiled.library(multirocket.SOURCE, "test", defines=(path,))
        kernel = compiled.bind(lib, multirocket.FUNCTION, multirocket.SIGNATURE)
        ours = multirocket._run(kernel, *multirocket.prepared(X, False), multirocket.parameters(fitted), None, 1)
        np.testing.assert_array_equal(ours, _sktime(fitted, X))


@pytest.fixture
def fresh_kernels(tmp_path, monkeypatch):
    """Kernels built (or not) again, into an empty cache."""
    monkeypatch.setenv("SKILLBANK_CACHE_DIR", str(tmp_path))
    rocket._kernel.cache_clear(), multirocket._kernel.cache_clear()
    yield monkeypatch
    rocket._kernel.cache_clear(), multirocket._kernel.cache_clear()


def _both(X):
    return [
        (rocket, Rocket(num_kernels=200, random_state=5).fit(X)),
        (multirocket, MultiRocketMultivariate(num_kernels=84, random_state=5).fit(X)),
    ]


def test_without_a_compiler_sktimes_kernels_give_the_features(fresh_kernels):
    fresh_kernels.setenv("CC", "no-such-compiler")
    X = _panel(4, 2, 30, seed=6)
    for module, fitted in _both(X):
        with pytest.warns(UserWarning, match="no C compiler"):
            out = module.transform(X, fitted, n_jobs=2)
        np.testing.assert_array_equal(out, _sktime(fitted, X))


def test_a_kernel_that_fails_its_check_is_not_used(fresh_kernels):
    fresh_kernels.setattr(rocket, "_same_as_sktime", lambda kernel: False)
    fresh_kernels.setattr(multirocket, "_same_as_sktime", lambda kernel: False)
    X = _panel(4, 2, 30, seed=7)
    for module, fitted in _both(X):
        with pytest.warns(UserWarning, match="does not give sktime's features"):
            out = module.transform(X, fitted)
        np.testing.assert_array_equal(out, _sktime(fitted, X))


def test_rocket_on_eight_or_more_channels_is_left_to_sktime():
    X = _panel(3, 9, 30, seed=8)
    fitted = Rocket(num_kernels=200, random_state=6).fit(X)
    assert fitted.kernels[5].max() > rocket.MAX_CHANNELS
    np.testing.assert_array_equal(rocket.transform(X, fitted), _sktime(fitted, X))


@pytest.mark.parametrize("kind, kernels", [("rocket", 400), ("multirocket", 168)])
def test_detach_rocket_gives_the_naive_fit_with_our_kernels(kind, kernels):
    rng = np.random.default_rng(9)
    y = np.repeat(["a", "b", "c"], 12)
    X = _panel(36, 3, 60, seed=9) + 3 * (np.arange(36) // 12)[:, None, None] * np.sin(np.linspace(0, 6, 60))
    test = X[::5] + rng.normal(0, 0.1, X[::5].shape)
    models = {
        implementation: DetachRocketClassifier(kind, kernels, implementation=implementation, random_state=2).fit(X, y)
        for implementation in ("naive", "fast")
    }
    naive, fast = models["naive"], models["fast"]
    np.testing.assert_array_equal(fast._features(test), naive._features(test))
    np.testing.assert_array_equal(fast.feature_mask_, naive.feature_mask_)
    np.testing.assert_array_equal(fast.sfd_.accuracy, naive.sfd_.accuracy)
    assert fast.full_alpha_ == naive.full_alpha_
    np.testing.assert_array_equal(fast.predict(test), naive.predict(test))
