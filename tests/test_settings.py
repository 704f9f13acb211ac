"""The estimator's settings, listed and checked once (estimate/settings.py), and the door every
frame passes once (estimate/frame.py)."""

import sys

import numpy as np
import pytest

import blurlib
from blurlib import EstimatorSettings, LoomingMonitor, blur_map, mean_blur, psf_fit
from blurlib.analysis.experiment import sequence_blur
from blurlib.estimate import _window
from blurlib.estimate.settings import SETTING_NAMES, settings_of
from blurlib.io.datasets import ImageSequence
from blurlib.io import images as _images
from blurlib.simulate.patterns import checkerboard

IMG = checkerboard(2.5, 28.0, (160, 192), seed=11)


def _same(a, b):
    for f in ("sigma", "status", "level", "n_edge", "misfit", "model"):
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=f in ("sigma", "misfit")), f
    assert (a.levels, a.psf, a.block, a.noise_sigma) == (b.levels, b.psf, b.block, b.noise_sigma)


def test_the_settings_are_listed_once_and_every_taker_takes_them_by_name_or_as_one_object():
    assert SETTING_NAMES == ("sigma_a", "sigma_b", "block", "inversion", "presmooth", "snr", "min_edge_pixels",
                             "precision", "pyramid", "psf", "lines", "texture")
    kw = {"psf": "disc", "block": 32, "snr": 6.0}
    s = EstimatorSettings(**kw)
    _same(blur_map(IMG, s), blur_map(IMG, **kw))
    assert mean_blur(IMG, 0.5, s) == mean_blur(IMG, 0.5, **kw)
    fit = psf_fit(IMG, settings=s)  # each candidate replaces the settings' psf
    assert fit == psf_fit(IMG, block=32, snr=6.0) and fit.models == ("gaussian", "disc")
    m1, m2 = LoomingMonitor(20.0, 300.0, settings=s), LoomingMonitor(20.0, 300.0, **kw)
    assert m1.settings == m2.settings == s and m1.psf == "disc"
    seq = ImageSequence(frames=[IMG, IMG[::-1].copy()], name="t")
    a = sequence_blur(seq, settings=s)
    b = sequence_blur(seq, settings=kw)
    assert a.equals(b) and np.isfinite(a["blur_mean"]).all()


@pytest.mark.parametrize("taker", ["blur_map", "mean_blur", "monitor", "sequence_blur"])
def test_an_unknown_setting_is_a_type_error_naming_it_wherever_it_is_given(taker):
    call = {
        "blur_map": lambda: blur_map(IMG, blok=8),
        "mean_blur": lambda: mean_blur(IMG, blok=8),
        "monitor": lambda: LoomingMonitor(20.0, 300.0, blok=8),
        "sequence_blur": lambda: sequence_blur(ImageSequence(frames=[IMG], name="t"), settings={"blok": 8}),
    }[taker]
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) \['blok'\].*block"):
        call()


def test_settings_and_keywords_together_are_refused_and_a_map_takes_none():
    with pytest.raises(TypeError, match="not both"):
        blur_map(IMG, EstimatorSettings(), block=32)
    with pytest.raises(TypeError, match="must be a blurlib.EstimatorSettings"):
        blur_map(IMG, 2.0)  # the old positional sigma_a
    with pytest.raises(TypeError, match="not both"):
        LoomingMonitor(20.0, 300.0, psf="disc", settings=EstimatorSettings())
    bm = blur_map(IMG)
    with pytest.raises(TypeError, match=r"BlurMap.*\['psf'\]"):
        mean_blur(bm, psf="disc")  # a measured map cannot be measured again with other settings


@pytest.mark.parametrize("name, value, err, match", [
    ("block", 0, ValueError, "block must be a positive integer"),
    ("block", 16.0, TypeError, "block must be an integer"),
    ("snr", -1.0, ValueError, "snr must be a non-negative"),
    ("snr", float("nan"), ValueError, "snr"),
    ("min_edge_pixels", 0, ValueError, "min_edge_pixels"),
    ("precision", 0.0, ValueError, "precision must be a positive"),
    ("precision", "x", ValueError, "precision"),
    ("inversion", "fast", ValueError, "inversion must be 'exact' or 'approx'"),
    ("psf", "airy", ValueError, "psf must be one of"),
    ("lines", 1, TypeError, "lines must be True or False"),
    ("texture", "yes", TypeError, "texture must be True or False"),
    ("pyramid", None, TypeError, "pyramid must be True or False"),
    ("sigma_a", 2.0, ValueError, "give both sigma_a and sigma_b"),
    ("presmooth", -0.5, ValueError, "presmooth must be >= 0"),
])
def test_a_bad_setting_fails_when_the_settings_are_made_naming_itself(name, value, err, match):
    with pytest.raises(err, match=match):
        EstimatorSettings(**{name: value})


def test_equal_values_make_equal_settings_whatever_their_numpy_types():
    a = EstimatorSettings(block=np.int64(24), snr=np.float32(6.0), lines=np.True_, sigma_a=np.float64(1.0),
                          sigma_b=2)
    b = EstimatorSettings(block=24, snr=6.0, lines=True, sigma_a=1.0, sigma_b=2.0)
    assert a == b and hash(a) == hash(b)
    assert type(a.block) is int and type(a.snr) is float and a.lines is True
    assert a.pairs == ((1.0, 2.0),) and a.scales == [(0.5, 1.0, 2.0)]
    assert EstimatorSettings(inversion="approx").presmooth_used == 0.0  # the published method's
    assert EstimatorSettings(psf="disc").pairs != EstimatorSettings().pairs  # a tabulated model's levels
    assert a.replace(block=32).block == 32 and a.block == 24
    with pytest.raises(ValueError, match="block"):
        a.replace(block=-1)


def _count_doors(monkeypatch):
    """Count the calls of the dtype rule (io.images.estimator_input) from every module that holds it."""
    calls = []
    orig = _images.estimator_input

    def counted(image):
        calls.append(1)
        return orig(image)

    for name, mod in list(sys.modules.items()):
        if name.startswith("blurlib") and getattr(mod, "estimator_input", None) is orig:
            monkeypatch.setattr(mod, "estimator_input", counted)
    return calls


@pytest.mark.parametrize("image", [IMG, np.dstack([IMG] * 3), IMG.astype(np.float64) / 255.0,
                                   IMG.astype(np.int32)], ids=["grey", "rgb", "float", "int32"])
def test_a_frame_is_checked_and_converted_once_on_its_way(image, monkeypatch):
    calls = _count_doors(monkeypatch)
    blur_map(image)
    assert len(calls) == 1
    del calls[:]
    blur_map(image, texture=True)
    assert len(calls) == 1
    monkeypatch.setattr(_window, "_PLANS", {})
    for k in range(3):  # the normal path, then the planned one
        del calls[:]
        mean_blur(image, 0.5)
        assert len(calls) == 1, k
    mon = LoomingMonitor(20.0, 300.0)
    for k in range(3):
        del calls[:]
        mon.update(image)
        assert len(calls) == 1, k
    del calls[:]
    blur_map(image, noise=1.0)  # the given noise in luminance units, from the same converted frame
    assert len(calls) == 1


def test_settings_sent_to_a_worker_resolve_the_psf_to_the_package_model():
    import pickle

    from blurlib.estimate import DISC

    s = pickle.loads(pickle.dumps(EstimatorSettings(psf="disc", block=24)))
    assert s == EstimatorSettings(psf="disc", block=24) and s.model is DISC  # its shipped tables, not new ones


def test_the_package_face_exports_the_settings():
    assert blurlib.EstimatorSettings is EstimatorSettings
    assert settings_of({}, "x") == EstimatorSettings()
