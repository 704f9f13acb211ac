"""The online monitor equals the offline pipeline exactly, frame by frame, on a real approach."""

import math
import re
from collections.abc import Sequence
import warnings

import numpy as np
import pandas as pd
import pytest

import blurlib
from blurlib.analysis import experiment
from blurlib.io.datasets import ImageSequence, load_synthetic
from blurlib.estimate import mean_blur
from blurlib.collision.filters import kalman_filter, moving_average
from blurlib.collision.looming import collision_warning, looming, time_to_contact
from blurlib.collision.monitor import BlurMeasurement, LoomingMonitor, MonitorState, warmed_up

SPEED, R_MIN = 20.0, 400.0


#: Frames replaced by a flat grey image (no edge, so no valid block: a NaN blur), among them a
#: run of two and the first frames of the moving average's start-up.
BLANK = (2, 9, 10, 26)


class _WithBlanks(Sequence):
    """A sequence's lazy frames with the frames in BLANK replaced by flat grey."""

    def __init__(self, frames):
        self.frames = frames

    def __len__(self):
        return len(self.frames)

    def __getitem__(self, i):
        img = self.frames[i]
        return np.full_like(img, 128) if i in BLANK else img


@pytest.fixture(scope="module")
def rendered(synthetic_data):
    """The make-data 25 mm approach (1000 -> 200 mm), frames on disk."""
    return load_synthetic(synthetic_data, "25mm", 1)


@pytest.fixture(scope="module")
def approach(rendered):
    """... with blank frames: NaN blur where they are."""
    return ImageSequence(frames=_WithBlanks(rendered.frames), range_mm=rendered.range_mm, name=rendered.name)


@pytest.fixture(scope="module")
def offline(approach):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return experiment.sequence_blur(approach, window=0.5, progress=False)


@pytest.fixture(scope="module")
def online(approach):
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, kalman=True, history=None)
    return mon, mon.run(approach)


def _eq(a, b):
    np.testing.assert_array_equal(np.asarray(a, float), np.asarray(b, float))


def test_monitor_equals_offline_pipeline_on_an_approach(offline, online):
    mon, hist = online
    blur = offline["blur_mean"].to_numpy(float)
    assert set(BLANK) <= set(np.flatnonzero(np.isnan(blur)))  # NaN frames are exercised
    assert np.isfinite(blur).sum() >= 15
    _eq(hist["blur"], blur)
    raw = looming(blur, offset=0.0)
    ma = moving_average(raw, 15, mode="trailing")
    _eq(hist["looming_raw"], raw)
    _eq(hist["looming"], ma)
    _eq(hist["looming_kalman"], kalman_filter(raw))
    np.testing.assert_array_equal(hist["warning"].to_numpy(bool),
                                  collision_warning(ma, SPEED, R_MIN) & warmed_up(raw, 15))
    np.testing.assert_array_equal(hist["warming_up"].to_numpy(bool), ~warmed_up(raw, 15))
    _eq(hist["time_to_contact"], time_to_contact(ma))
    _eq(hist["n_valid_blocks"], offline["n_valid_blocks"])
    _eq(hist["n_window_blocks"], offline["n_window_blocks"])
    _eq(hist["n_beyond_range"], offline["n_beyond_range"])
    assert list(hist["frame"]) == list(range(len(offline)))
    # start-up: no looming on the first frame, so no warning and no time to contact
    assert np.isnan(hist["looming_raw"].iloc[0]) and np.isnan(hist["looming"].iloc[0])
    assert not hist["warning"].iloc[0] and np.isnan(hist["time_to_contact"].iloc[0])
    assert hist["warning"].any() and np.isfinite(hist["looming"]).sum() > 30
    nan = hist["blur"].isna()
    assert hist.loc[nan, "reason"].str.startswith("no valid block").all()
    assert (hist.loc[~nan, "reason"] == "").all()
    assert mon.n_frames == len(offline)


def test_blur_equals_mean_blur_on_one_frame(approach, online):
    _, hist = online
    k = 5
    assert hist["blur"].iloc[k] == mean_blur(approach.frames[k], 0.5)


@pytest.mark.parametrize("psf", blurlib.estimate.PSF_NAMES)
def test_psf_is_passed_to_the_estimator(approach, psf):
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, psf=psf, block=32)
    frame = approach.frames[3]
    assert mon.settings.psf == psf and mon.psf == psf
    assert mon.update(frame).blur == mean_blur(frame, 0.5, psf=psf, block=32)


@pytest.mark.parametrize("kw", [
    dict(ma_window=1), dict(ma_window=4, offset=0.3), dict(ma_window=15, offset=-0.1, dt=0.5),
    dict(ma_window=7, power=2.0), dict(ma_window=40),
])
def test_cue_path_equals_offline_with_gaps(kw):
    """Random cue series with NaN runs, a leading NaN and non-positive values."""
    rng = np.random.default_rng(4)
    g = 1.0 + rng.random(120)
    g[[0, 1, 17, 40, 41, 42, 80]] = np.nan
    g[60] = 0.0
    g[61] = -0.5
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, kalman=True, history=None, **kw)
    states = [mon.update_cue(v) for v in g]
    dt = kw.get("dt", 1.0)
    raw = looming(g, dt, power=kw.get("power", 1.0), offset=kw.get("offset", 0.0))
    ma = moving_average(raw, kw["ma_window"], mode="trailing")
    _eq([s.looming_raw for s in states], raw)
    _eq([s.looming for s in states], ma)
    _eq([s.looming_kalman for s in states], kalman_filter(raw, dt))
    _eq([s.time_to_contact for s in states], time_to_contact(ma))
    ready = warmed_up(raw, kw["ma_window"])
    assert [s.warning for s in states] == list(collision_warning(ma, SPEED, R_MIN) & ready)
    assert [s.warming_up for s in states] == list(~ready)
    assert states[0].reason == "no cue value" and states[2].reason == ""


def test_looming_table_rules_and_kalman_warning(offline):
    """With looming_table's validity rules the monitor equals its trailing columns."""
    tab = experiment.looming_table(offline, ma_mode="trailing", min_valid_blocks=3,
                                   max_beyond_fraction=0.5)
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, min_valid_blocks=3, max_beyond_fraction=0.5,
                         kalman=True, warn_on="kalman", history=None)
    for _, row in offline.iterrows():
        m = BlurMeasurement(float(row.blur_mean) if not math.isnan(row.blur_mean) else math.nan,
                            int(row.n_valid_blocks), int(row.n_window_blocks), int(row.n_beyond_range))
        mon.update_cue(_apply_rules(mon, m))
    hist = mon.history()
    _eq(hist["looming_raw"], tab["looming_raw"])
    _eq(hist["looming"], tab["looming_ma"])
    _eq(hist["looming_kalman"], tab["looming_kalman"])
    np.testing.assert_array_equal(hist["warning"], collision_warning(tab["looming_kalman"].to_numpy(), SPEED, R_MIN)
                                  & warmed_up(tab["looming_raw"].to_numpy(), 15))
    _eq(hist["time_to_contact"], time_to_contact(tab["looming_kalman"].to_numpy()))


def _apply_rules(mon, m):
    """The monitor's own rules, as measure() applies them, on a measurement made offline."""
    edge = m.n_valid_blocks + m.n_beyond_range
    bad = (m.n_valid_blocks < mon.min_valid_blocks
           or (edge > 0 and m.n_beyond_range / edge >= mon.max_beyond_fraction))
    return BlurMeasurement(math.nan if bad else m.blur, m.n_valid_blocks, m.n_window_blocks,
                           m.n_beyond_range, "rule" if bad else "")


def test_measure_applies_the_rules_like_looming_table(approach, offline):
    tab = experiment.looming_table(offline, min_valid_blocks=3, max_beyond_fraction=0.5)
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, min_valid_blocks=3, max_beyond_fraction=0.5)
    for k in np.flatnonzero(tab["blur_valid"].to_numpy() != np.isfinite(offline["blur_mean"]))[:2].tolist() + [0]:
        m = mon.measure(approach.frames[k])
        assert (not math.isnan(m.blur)) == bool(tab["blur_valid"].iloc[k]), k
        assert mon.n_frames == 0  # measuring does not advance the state


def test_reset_starts_over_and_history_is_bounded():
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, ma_window=3, history=4)
    first = [mon.update_cue(v) for v in (5.0, 5.2, 5.5, np.nan, 6.0, 6.4)]
    assert len(mon.history()) == 4 and list(mon.history()["frame"]) == [2, 3, 4, 5]
    assert len(mon._sums) == 3  # the moving-average state is ma_window long, whatever the run
    mon.reset()
    assert mon.n_frames == 0 and mon.last is None and len(mon.history()) == 0
    again = [mon.update_cue(v) for v in (5.0, 5.2, 5.5, np.nan, 6.0, 6.4)]
    pd.testing.assert_frame_equal(pd.DataFrame(again), pd.DataFrame(first))
    none = LoomingMonitor(speed=SPEED, r_min=R_MIN, history=0)
    none.update_cue(1.0)
    assert none.history().empty and list(none.history().columns)[:2] == ["frame", "blur"]


def test_memory_is_constant_per_frame():
    import tracemalloc

    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, ma_window=15, history=10, kalman=True)
    values = 5.0 + np.random.default_rng(1).random(2100)
    tracemalloc.start()
    try:
        for v in values[:100]:
            mon.update_cue(v)
        before = tracemalloc.get_traced_memory()[0]
        for v in values[100:]:
            mon.update_cue(v)
        after = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    # 2000 more frames: kept states alone would take ~1 MB; the monitor holds a fixed amount
    assert after - before < 20_000, after - before
    assert len(mon._states) == 10 and len(mon._sums) == len(mon._counts) == 15


def test_unreadable_frames_nan_or_raise(rendered, tmp_path):
    approach = rendered
    bad = tmp_path / "frame_bad.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    frames = [approach.paths[0], approach.paths[1], bad, None, np.zeros((4,), np.uint8), approach.paths[2]]
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, on_error="nan", history=None)
    with pytest.warns(RuntimeWarning, match="LoomingMonitor: frame") as rec:
        hist = mon.run(frames)
    named = [re.match(r"LoomingMonitor: (frame \d+)", str(w.message)) for w in rec]
    assert [m.group(1) for m in named if m] == ["frame 2", "frame 3", "frame 4"]
    assert hist["blur"].isna().tolist() == [False, False, True, True, True, False]
    assert "frame_bad.png" in hist["reason"].iloc[2] and "None" in hist["reason"].iloc[3]
    blur = hist["blur"].to_numpy(float)
    _eq(hist["looming_raw"], looming(blur))
    _eq(hist["looming"], moving_average(looming(blur), 15))
    strict = LoomingMonitor(speed=SPEED, r_min=R_MIN)
    strict.update(approach.paths[0])
    with pytest.raises(ValueError, match="frame_bad.png"):
        strict.update(bad)
    with pytest.raises(TypeError, match="None"):
        strict.update(None)
    with pytest.warns(RuntimeWarning, match=r"frame 1 \('.*frame_bad.png'\) cannot be measured"):
        m = LoomingMonitor(speed=SPEED, r_min=R_MIN, on_error="nan")
        m.update_cue(1.0)
        assert m.update(bad).reason.startswith("ValueError: cannot read image")
    # a window rectangle too large for the frame is a setting's error, raised even with "nan"
    big = LoomingMonitor(speed=SPEED, r_min=R_MIN, window=(0, 0, 5000, 5000), on_error="nan")
    with pytest.raises(ValueError, match="window"):
        big.update(approach.paths[0])


@pytest.mark.parametrize("kw,exc,word", [
    (dict(speed=0.0), ValueError, "speed"), (dict(speed="fast"), TypeError, "speed"),
    (dict(r_min=-1.0), ValueError, "r_min"), (dict(ma_window=0), ValueError, "ma_window"),
    (dict(ma_window=2.0), TypeError, "ma_window"), (dict(offset=math.inf), ValueError, "offset"),
    (dict(window=1.5), ValueError, "window"), (dict(window="centre"), TypeError, "window"),
    (dict(window=(10, 10, 5, 20)), ValueError, "window"), (dict(psf=3), TypeError, "psf"),
    (dict(psf="no-such-psf"), ValueError, "psf"),
    (dict(dt=0.0), ValueError, "dt"), (dict(power=0.0), ValueError, "power"),
    (dict(min_valid_blocks=0), ValueError, "min_valid_blocks"),
    (dict(max_beyond_fraction=0.0), ValueError, "max_beyond_fraction"),
    (dict(kalman=1), TypeError, "kalman"), (dict(kalman_r=0.0), ValueError, "kalman_r"),
    (dict(kalman_q=-1.0), ValueError, "kalman_q"), (dict(warn_on="raw"), ValueError, "warn_on"),
    (dict(warn_on="kalman"), ValueError, "kalman=True"), (dict(on_error="skip"), ValueError, "on_error"),
    (dict(history=-1), ValueError, "history"), (dict(history=2.5), TypeError, "history"),
    (dict(blokc=16), TypeError, "blokc"), (dict(block=0), ValueError, "block"),
    (dict(snr=-1.0), ValueError, "snr"),
])
def test_constructor_validation(kw, exc, word):
    args = dict(speed=SPEED, r_min=R_MIN)
    args.update(kw)
    with pytest.raises(exc, match=word):
        LoomingMonitor(**args)


def test_update_cue_and_run_validation():
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN)
    with pytest.raises(TypeError, match="value"):
        mon.update_cue("1.0")
    with pytest.raises(TypeError, match="frames"):
        mon.run(np.zeros((8, 8)))
    assert isinstance(mon.update_cue(1.0), MonitorState)
    assert blurlib.LoomingMonitor is LoomingMonitor
    assert "n_frames=1" in repr(mon)


def test_floor_gives_the_corrected_form_offline():
    """With floor=sigma0 the monitor's looming is the offline corrected form on c = sqrt(b^2 - s0^2)."""
    from blurlib.collision.filters import moving_average
    from blurlib.collision.looming import looming

    rng = np.random.default_rng(3)
    blur = np.sqrt(0.8**2 + np.linspace(0.5, 6.0, 30) ** 2) * (1 + 0.01 * rng.standard_normal(30))
    blur[[4, 11]] = np.nan
    blur[7] = 0.5  # below the floor: defocus part 0
    floor, offset = 0.8, 1.7
    m = LoomingMonitor(speed=20.0, r_min=300.0, ma_window=5, offset=offset, floor=floor)
    states = [m.update_cue(b) for b in blur]
    with np.errstate(invalid="ignore"):
        c = np.where(np.isnan(blur), np.nan, np.sqrt(np.maximum(blur**2 - floor**2, 0.0)))
    raw = looming(c, offset=offset)
    np.testing.assert_array_equal([s.looming_raw for s in states], raw)
    np.testing.assert_array_equal([s.looming for s in states], moving_average(raw, 5, mode="trailing"))
    np.testing.assert_array_equal([s.blur for s in states], blur)  # the state keeps the measured blur
    # floor 0 is the paper's and finite-focus path, unchanged
    m0 = LoomingMonitor(speed=20.0, r_min=300.0, ma_window=5, offset=offset)
    np.testing.assert_array_equal([m0.update_cue(b).looming_raw for b in blur], looming(blur, offset=offset))


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_floor_must_be_finite_and_non_negative(bad):
    with pytest.raises(ValueError, match="floor must be a finite number >= 0"):
        LoomingMonitor(speed=20.0, r_min=300.0, floor=bad)


# --- warming up (issue 28) ----------------------------------------------------------------------
def test_no_warning_while_the_average_fills():
    """A series above the threshold from its first looming value: the default (ma_window)
    holds the warning off until the window has taken ma_window values; warmup=1 does not."""
    g = 5.0 * 1.2 ** np.arange(12)  # looming 1/6 per frame, far above 20 / 400
    late = LoomingMonitor(speed=SPEED, r_min=R_MIN, ma_window=5)
    states = [late.update_cue(v) for v in g]
    assert [s.warning for s in states] == [False] * 5 + [True] * 7
    assert [s.warming_up for s in states] == [True] * 5 + [False] * 7
    early = LoomingMonitor(speed=SPEED, r_min=R_MIN, ma_window=5, warmup=1)
    assert [early.update_cue(v).warning for v in g] == [False] + [True] * 11


def test_warmup_counts_finite_values_and_restarts_on_reset():
    mon = LoomingMonitor(speed=SPEED, r_min=R_MIN, ma_window=3, warmup=2)
    g = [1.0, np.nan, 2.0, 4.0, 8.0, 16.0]  # finite looming from frame 3 on
    assert [mon.update_cue(v).warming_up for v in g] == [True, True, True, True, False, False]
    mon.reset()
    assert mon.update_cue(1.0).warming_up


@pytest.mark.parametrize("bad, exc", [(0, ValueError), (2.0, TypeError), (True, TypeError)])
def test_warmup_is_checked(bad, exc):
    with pytest.raises(exc, match="warmup"):
        LoomingMonitor(speed=SPEED, r_min=R_MIN, warmup=bad)
