"""The paper's estimator as published (blurlib.estimate.hu2006): the closed form, its ceiling, its penumbra."""

import math

import numpy as np
import pytest

from blurlib.estimate import BlockStatus
from blurlib.estimate.hu2006 import hu2006_ceiling, hu2006_map, hu2006_pixel_map
from blurlib.io.datasets import ImageSequence
from blurlib.analysis.experiment import sequence_blur
from blurlib.simulate.patterns import step_edge


def _closed_form_at_edge(sigma, a=4.0, b=8.0):
    """The published closed form of the edge ratio r_0(sigma) (SCIENCE of the method, by hand)."""
    sa, sb = math.hypot(sigma, a), math.hypot(sigma, b)
    r0 = (1 / sigma - 1 / sa) / (1 / sa - 1 / sb)
    return a * b / ((b - a) * r0 + b)


@pytest.mark.parametrize("sigma", [0.7, 1.0, 2.0, 3.0])
def test_an_edge_block_reads_the_closed_form_of_the_edge_ratio(sigma):
    img = step_edge(sigma, shape=(96, 96), noise=0.0, amplitude=160.0)
    bm = hu2006_map(img)
    # the blocks on the edge (it runs down the middle column): the largest ratio is the edge's;
    # the pixel box (1/12 px^2) adds to the blur in quadrature
    on_edge = bm.sigma[2:-2, bm.sigma.shape[1] // 2 - 1:bm.sigma.shape[1] // 2 + 1]
    want = _closed_form_at_edge(math.sqrt(sigma**2 + 1 / 12))
    assert np.allclose(on_edge, want, rtol=0.08), (on_edge.ravel()[:4], want)
    assert (bm.status[:, :4] == BlockStatus.NO_EDGE).all()  # flat far from the edge


@pytest.mark.parametrize("sigma", [8.0, 16.0, 24.0])
def test_large_blur_reads_near_the_ceiling_not_the_blur(sigma):
    # past sigma_b every reading sits near the closed form's ceiling (3.43 px for 4, 8): the
    # blur "too large to compute" of the paper; at the centre of a wide edge the differences
    # fall below the threshold and the blocks have no reading at all
    bm = hu2006_map(step_edge(sigma, shape=(256, 256), noise=0.0, amplitude=200.0))
    v = bm.sigma[bm.valid]
    assert v.size and np.all(np.abs(v / hu2006_ceiling() - 1) < 0.2) and v.max() < sigma / 2
    assert hu2006_ceiling(2.0, 4.0) == pytest.approx(8 * 6 / 28)


def test_the_pixel_map_has_a_penumbra_of_larger_blur_beside_each_edge():
    img = step_edge(1.0, shape=(64, 64), noise=0.0, amplitude=160.0)
    row = hu2006_pixel_map(img)[32, 32:44]  # from the edge outwards
    assert np.all(np.diff(row[np.isfinite(row)]) > 0)
    assert row[0] < 1.2 and np.nanmax(row) > 2.5


def test_a_flat_image_has_no_reading():
    assert (hu2006_map(np.full((64, 64), 100, np.uint8)).status == BlockStatus.NO_EDGE).all()
    assert np.isnan(hu2006_pixel_map(np.full((16, 16), 7, np.uint8))).all()


def test_bad_arguments_are_named():
    img = np.zeros((32, 32), np.uint8)
    with pytest.raises(ValueError, match="sigma_a < sigma_b"):
        hu2006_map(img, sigma_a=4.0, sigma_b=2.0)
    with pytest.raises(ValueError, match="block must be a positive integer"):
        hu2006_map(img, block=0)
    with pytest.raises(ValueError, match="smaller than one block"):
        hu2006_map(np.zeros((4, 4), np.uint8))
    with pytest.raises(TypeError, match="min_difference must be a finite number"):
        hu2006_pixel_map(img, min_difference="1")


def test_the_experiment_runs_either_estimator():
    frames = [step_edge(s, shape=(96, 96), noise=0.5) for s in (1.0, 1.5, 2.0)]
    seq = ImageSequence(frames=frames, range_mm=np.array([900.0, 880.0, 860.0]), name="edges")
    hu = sequence_blur(seq, window=1.0, estimator="hu2006")
    ex = sequence_blur(seq, window=1.0)
    assert list(hu.columns) == list(ex.columns)
    assert np.all(np.diff(hu["blur_mean"]) > 0) and np.all(np.diff(ex["blur_mean"]) > 0)
    with pytest.raises(ValueError, match="estimator must be one of"):
        sequence_blur(seq, estimator="hu")
    with pytest.raises(TypeError, match="that hu2006_map does not take"):
        sequence_blur(seq, estimator="hu2006", settings={"psf": "disc"})
