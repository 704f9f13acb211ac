"""The fast estimator against its loop-by-loop reference (same algorithm, same filters).

blurlib.estimate._reference measures each plane's edge pixels one at a time; blur_map does it with
array operations (shifted comparisons, a grey dilation for the opposite-edge check,
fancy indexing, bincount). They must agree to 1e-6 relative, block status for block status.
"""

import numpy as np
import pytest

from blurlib import blur_map
from blurlib.simulate import camera, optics
from blurlib.estimate._reference import reference_blur_map
from blurlib.io.datasets import load_fpd_xp005
from blurlib.simulate.patterns import checkerboard, step_edge


def _thin_lines():
    img = np.full((96, 96), 200, np.uint8)
    img[:, 30:33] = 40  # a 3 px dark line
    img[:, 60:70] = 40  # a 10 px bar
    return img


def _saturated():
    return step_edge(2.0, (96, 96), theta=0.3, low=100, amplitude=200, seed=1)


def _rendered_disc():
    fr = camera.render(optics.paper_camera("25mm"), camera.Checkerboard(), 700.0, seed=4)
    return fr.image[160:320, 220:420]


CASES = {
    "edge-2px": lambda: step_edge(2.0, (96, 96), theta=0.4, seed=1),
    "edge-9px": lambda: step_edge(9.0, (192, 192), theta=1.0, seed=3),
    "board-3px": lambda: checkerboard(3.0, 30, (96, 128), seed=2),
    "thin-lines": _thin_lines,
    "saturated": _saturated,
    "disc-render": _rendered_disc,
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("kwargs", [{}, {"pyramid": False}, {"inversion": "approx"},
                                    {"sigma_a": 1.5, "sigma_b": 3.0}], ids=str)
def test_fast_equals_reference(case, kwargs):
    img = CASES[case]()
    fast, ref = blur_map(img, **kwargs), reference_blur_map(img, **kwargs)
    np.testing.assert_array_equal(fast.status, ref.status)
    np.testing.assert_array_equal(fast.level, ref.level)
    np.testing.assert_array_equal(fast.n_edge, ref.n_edge)
    np.testing.assert_allclose(fast.sigma, ref.sigma, rtol=1e-6, equal_nan=True)


def test_fast_equals_reference_on_a_real_frame():
    seq = load_fpd_xp005()  # the repository's sample: img1 at even Z
    z = list(seq.z_mm)
    for Z in (10, -50, -84):
        img = seq.frames[z.index(Z)][100:260, 100:260]
        fast, ref = blur_map(img), reference_blur_map(img)
        np.testing.assert_array_equal(fast.status, ref.status)
        np.testing.assert_allclose(fast.sigma, ref.sigma, rtol=1e-6, equal_nan=True)
        assert np.isfinite(fast.sigma).any(), Z


@pytest.mark.parametrize("case", ["disc-render"])
def test_fast_equals_reference_with_the_disc_model(case):
    # a tabulated model also keeps only edge pixels on straight edges (the fast path's
    # helper, shared); the rest of the measurement is the loop-by-loop one
    img = CASES[case]()
    fast, ref = blur_map(img, psf="disc"), reference_blur_map(img, psf="disc")
    np.testing.assert_array_equal(fast.status, ref.status)
    np.testing.assert_array_equal(fast.n_edge, ref.n_edge)
    np.testing.assert_allclose(fast.sigma, ref.sigma, rtol=1e-6, equal_nan=True)
    assert fast.valid.any()
