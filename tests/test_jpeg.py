"""The JPEG check on the compiled path (issue 29): ``jpeg_steps`` against the NumPy code it
replaced, kept here as the reference, on grey and colour frames, uint8 and not, JPEG-encoded at
several qualities and never encoded, odd and tiny sizes, constant regions; and its parts (the
blocks, the coefficients, the kinds of block, the counts, RMS distances and scores) bit for
bit against the NumPy expressions they replace.
"""

import math

import cv2
import numpy as np
import pytest

import blurlib
from blurlib.estimate import _kernels as kn
from blurlib.estimate import jpeg as J
from blurlib.io.images import estimator_input
from blurlib.simulate import patterns


# --- the reference: jpeg_steps as it was (NumPy passes over every frequency, step and block) ---
def _ref_gather(image):
    H, W = image.shape[0] // 8, image.shape[1] // 8
    k = max(1, int(math.ceil(math.sqrt(H * W / J.JPEG_BLOCKS))))
    rows = np.arange(0, H, k)
    cols = np.arange(0, W, k)
    px = (rows[:, None] * 8 + np.arange(8)[None, :]).ravel()
    pc = (cols[:, None] * 8 + np.arange(8)[None, :]).ravel()
    return image[np.ix_(px, pc)].astype(np.float64), rows.size, cols.size


def _ref_jpeg_steps(image) -> dict:
    if image.dtype != np.uint8:
        return {}
    H, W = image.shape[0] // 8, image.shape[1] // 8
    if H * W < J._JPEG_MIN_COUNT:
        return {}
    sub, nr, nc = _ref_gather(image)
    if sub.ndim == 2:
        return _ref_lattice_steps(sub, nr, nc)
    found = [_ref_lattice_steps(sub @ w, nr, nc) for w in (J._LUMA, J._LUMA[::-1])]
    return max(found, key=len)


def _ref_scores(lum, nr, nc):
    """The reference's intermediate arrays: blocks, coefficients, kinds, far, cnt, score, k, rms."""
    b = lum.reshape(nr, 8, nc, 8).transpose(0, 2, 1, 3).reshape(-1, 8, 8)
    u = [f[0] for f in J.JPEG_FREQUENCIES]
    v = [f[1] for f in J.JPEG_FREQUENCIES]
    d = (J._DCT @ b @ J._DCT.T)[:, u, v].T
    busy = np.any(np.abs(d) >= 1.0, axis=0)
    kinds = np.unique(np.rint(d[:, busy].T * 2.0), axis=0).shape[0] if busy.any() else 0
    q = np.arange(2, J._JPEG_MAX_STEP + 1, dtype=np.float64)[None, :, None]
    far = np.abs(d)[:, None, :] >= q / 2.0
    cnt = far.sum(axis=2)
    score = (np.cos(2.0 * np.pi * d[:, None, :] / q) * far).sum(axis=2) / np.maximum(cnt, 1)
    k = np.rint(d[:, None, :] / q)
    rms = np.sqrt(((d[:, None, :] - k * q) ** 2 * far).sum(axis=2) / np.maximum(cnt, 1))
    return b, d, kinds, q, far, cnt, score, k, rms


def _ref_lattice_steps(lum, nr, nc) -> dict:
    _, _, kinds, q, far, cnt, score, k, rms = _ref_scores(lum, nr, nc)
    if kinds < J._JPEG_MIN_KINDS:
        return {}
    ok = (cnt >= J._JPEG_MIN_COUNT) & (score >= J.JPEG_SCORE) & (rms <= J._JPEG_MAX_RMS)
    out = {}
    for i, f in enumerate(J.JPEG_FREQUENCIES):
        for j in np.nonzero(ok[i])[0][::-1]:
            step = int(q[0, j, 0])
            ks = np.unique(k[i, j][far[i, j]])
            if ks.size >= (J._JPEG_MIN_MULTIPLES if step > 2 else 2):
                out[f] = step
                break
    for a, b in J._JPEG_PAIRS:
        if a in out and b in out and abs(out[a] - out[b]) <= max(1.0, J._JPEG_PAIR_RATIO * min(out[a], out[b]) - min(
                out[a], out[b])):
            return out
    return {}


# --- the frames --------------------------------------------------------------------------------
def _texture(shape, sigma, seed, noise=0.0):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, shape[:2]).astype(np.float32), (0, 0), sigma)
    img = (img - img.mean()) * (60.0 / max(float(img.std()), 1e-6)) + 128.0
    if noise:
        img = img + rng.normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _colour(shape, sigma, seed, noise=0.0):
    return np.dstack([_texture(shape, sigma, seed + c, noise) for c in range(3)])


def _jpeg(image, quality):
    code = cv2.IMREAD_COLOR if image.ndim == 3 else cv2.IMREAD_UNCHANGED
    return cv2.imdecode(cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])[1], code)


def _frames():
    """(name, frame): grey and colour, encoded at several qualities and not, cropped off the
    grid, odd and tiny sizes, constant regions, patterns, float and 16-bit."""
    out = []
    for shape, sigma, seed in (((240, 320), 1.0, 1), ((480, 640), 2.0, 2), ((131, 517), 0.6, 3),
                               ((67, 1029), 3.0, 4), ((64, 64), 1.5, 5), ((72, 64), 1.2, 6)):
        for noise in (0.0, 1.5):
            g = _texture(shape, sigma, seed, noise)
            c = _colour(shape, sigma, seed, noise)
            out += [(f"grey{shape}s{sigma}n{noise}", g), (f"rgb{shape}s{sigma}n{noise}", c)]
            for q in (30, 50, 75, 85, 89, 90, 95, 98):
                gj, cj = _jpeg(g, q), _jpeg(c, q)
                out += [(f"grey{shape}q{q}n{noise}", gj), (f"bgr{shape}q{q}n{noise}", cj),
                        (f"rgb{shape}q{q}n{noise}", cj[..., ::-1]), (f"crop{shape}q{q}n{noise}", gj[3:, 5:])]
    g = _texture((200, 264), 1.0, 9, 1.0)
    half = g.copy()
    half[:, :130] = 77  # a constant half
    flat = np.full((160, 160), 200, np.uint8)
    flat[40:80, 40:120] = _texture((40, 80), 1.0, 10)
    for name, img in (("half", half), ("island", flat), ("zeros", np.zeros((96, 96), np.uint8)),
                      ("const", np.full((128, 128), 77, np.uint8)), ("tiny", _texture((32, 32), 1.0, 11)),
                      ("thin", _texture((8, 600), 1.0, 12)), ("tall", _texture((2000, 9), 1.0, 13)),
                      ("strip", _texture((8, 5000), 1.0, 14)), ("odd", _texture((63, 63), 1.0, 15)),
                      ("sat", np.clip(_texture((160, 200), 2.0, 16).astype(int) * 3 - 200, 0, 255).astype(np.uint8))):
        out.append((name, img))
        for q in (50, 90):
            out.append((f"{name}q{q}", _jpeg(img, q)))
            out.append((f"{name}rgbq{q}", _jpeg(np.dstack([img, img, img]), q)))
    for seed, square in ((0, 8), (1, 16), (2, 12), (3, 24)):
        board = patterns.checkerboard(1.5, square, (240, 320), noise=0.0, seed=seed)
        out += [(f"board{square}", board), (f"board{square}q75", _jpeg(board, 75))]
    out += [("float32", _texture((128, 128), 1.0, 17).astype(np.float32)),
            ("float64rgb", _colour((128, 128), 1.0, 18).astype(np.float64) / 255.0),
            ("uint16", _texture((128, 128), 1.0, 19).astype(np.uint16) * 256),
            ("rgba", np.dstack([_jpeg(_colour((120, 160), 1.0, 20), 75), np.full((120, 160), 255, np.uint8)]))]
    return out


FRAMES = _frames()


def _fpd_frames():
    from blurlib.io.datasets import read_image

    root = blurlib.__file__.rsplit("/blurlib/", 1)[0] + "/data/fpd-xp005/img/rep1/img1"
    import glob

    out = []
    for path in sorted(glob.glob(root + "/*.jpg"))[:6]:
        img = read_image(path)
        vga = cv2.resize(img, (640, 480), interpolation=cv2.INTER_LINEAR)
        out += [img, img[..., ::-1], vga, cv2.cvtColor(vga, cv2.COLOR_RGB2GRAY), cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)]
    return out


def test_the_frames_cover_both_answers():
    """The frame set holds JPEGs told and frames not told, grey and colour."""
    found = [bool(_ref_jpeg_steps(estimator_input(f))) for _, f in FRAMES]
    assert sum(found) > 40 and len(found) - sum(found) > 40


@pytest.mark.parametrize("name, frame", FRAMES, ids=[n for n, _ in FRAMES])
def test_jpeg_steps_is_the_numpy_code(name, frame):
    """The steps found (keys, values, their order and type) are the reference's."""
    new = blurlib.jpeg_steps(frame)
    old = _ref_jpeg_steps(estimator_input(frame))
    assert new == old and list(new) == list(old)
    assert all(type(s) is int for s in new.values())


def test_jpeg_steps_on_the_fpd_frames():
    """The real fpd-xp005 frames as stored (RGB and BGR), resized to 640 x 480, and grey."""
    frames = _fpd_frames()
    if not frames:
        pytest.skip("the fpd-xp005 sample is not in data/")
    for f in frames:
        assert blurlib.jpeg_steps(f) == _ref_jpeg_steps(estimator_input(f))


def _luma_sets(image):
    """The luminance planes of the gathered blocks (one per channel order), new and reference."""
    sub, nr, nc = J._gathered(image)
    ref, rnr, rnc = _ref_gather(image)
    assert (nr, nc) == (rnr, rnc) and sub.flags.c_contiguous and np.array_equal(sub, ref)
    if sub.ndim == 2:
        return [(sub, ref, nr, nc)]
    return [(sub @ w, ref @ w, nr, nc) for w in (J._LUMA, J._LUMA[::-1])]


@pytest.mark.parametrize("name, frame", [f for f in FRAMES if f[1].dtype == np.uint8 and min(f[1].shape[:2]) >= 64],
                         ids=[n for n, f in FRAMES if f.dtype == np.uint8 and min(f.shape[:2]) >= 64])
def test_the_parts_are_the_numpy_expressions_bit_for_bit(name, frame):
    """Blocks, coefficients, kinds of block, and for every frequency and step the count, the
    RMS distance (where the count passes) and the score (where the kernel computed it):
    equal to the reference's arrays, value by value (``==``, no tolerance)."""
    image = estimator_input(frame)
    for lum, ref_lum, nr, nc in _luma_sets(image):
        b = J._blocks(lum, nr, nc)
        rb, rd, kinds, q, far, rcnt, rscore, rk, rrms = _ref_scores(ref_lum, nr, nc)
        assert b.flags.c_contiguous and np.array_equal(b, rb)
        d, nkinds, cnt, rms, score, found = J._lattice_fit(b)
        assert np.array_equal(d, rd)
        assert nkinds == min(kinds, J._JPEG_MIN_KINDS)
        assert kn.jpeg_kinds(d, 10 ** 6) == kinds
        if kinds < J._JPEG_MIN_KINDS:
            assert cnt is None
            continue
        assert np.array_equal(cnt, rcnt)
        tested = cnt >= J._JPEG_MIN_COUNT
        assert np.array_equal(rms[tested], rrms[tested]) and np.isnan(rms[~tested]).all()
        if score is None:
            assert not (tested & (rrms <= J._JPEG_MAX_RMS)).any()
            continue
        seen = ~np.isnan(score)
        assert np.array_equal(score[seen], rscore[seen])
        assert not (seen & ~(tested & (rrms <= J._JPEG_MAX_RMS))).any()  # only where it can pass


@pytest.mark.parametrize("n", list(range(1, 300)) + [511, 512, 513, 1000, 1031, 4096, 10007, 100003])
def test_the_flat_pairwise_sum_is_numpy_sum(n):
    """``_pairwise_flat`` (no recursion) against ``np.sum`` of rows with zeros, signed zeros,
    large and small values."""
    rng = np.random.default_rng(n)
    a = rng.normal(0.0, 1.0, n) * 10.0 ** rng.integers(-8, 9, n)
    a[rng.random(n) < 0.4] = 0.0
    a[rng.random(n) < 0.05] = -0.0
    assert kn._pairwise_flat(a, n) == a.sum()
    z = np.full(n, -0.0)
    assert np.signbit(kn._pairwise_flat(z, n)) == np.signbit(z.sum())


def test_kinds_count_rows_as_numpy_unique_does():
    """Rows equal where every value compares equal (``-0.0 == 0.0``), busy where any value is
    at least 1 in magnitude; the count stops at the number asked for."""
    d = np.array([[1.0, 1.0, 0.2, -0.2, 3.0, 3.0, 0.9],
                  [0.2, -0.2, 0.0, 0.0, 1.0, 1.0000001, -0.9],
                  [0.0, 0.0, 0.0, 0.0, 2.0, 2.0, 0.0],
                  [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])  # rint(2 * 0.2) = 0, rint(-0.4) = -0
    busy = np.any(np.abs(d) >= 1.0, axis=0)
    ref = np.unique(np.rint(d[:, busy].T * 2.0), axis=0).shape[0]
    assert kn.jpeg_kinds(d, 100) == ref == 2
    assert kn.jpeg_kinds(d, 1) == 1
    assert kn.jpeg_kinds(np.zeros((4, 10)), 32) == 0
