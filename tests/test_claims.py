"""The claim table's verdict logic on constructed tables: a claim that holds, one that does not.

No golden numbers of the experiment: each table is built so that the paper's finding holds
(or fails) by construction, and the verdict must follow.
"""

import math

import numpy as np
import pandas as pd
import pytest

from blurlib.analysis import claims
from blurlib.collision.looming import focus_looming, true_looming

R = np.arange(1000.0, 199.0, -20.0)


def _run(lens, test, *, error=0.0, kalman_extra=0.01, blur=None, noise=0.0, seed=0):
    """One run's per-frame table with chosen MA errors (against both truths)."""
    rng = np.random.default_rng(seed)
    L, Lf = true_looming(R), focus_looming(R, 1000.0)
    b = np.linspace(1.0, 5.0, R.size) if blur is None else np.asarray(blur, float)
    err = np.full(R.size, error) if np.isscalar(error) else np.asarray(error, float)
    ma = L + err
    raw = ma + noise * rng.standard_normal(R.size)
    df = pd.DataFrame({
        "lens": lens, "test": test, "frame": np.arange(R.size), "range_mm": R, "focus_mm": 1000.0,
        "blur_mean": b, "blur_std": 0.1 * b, "blur_valid": True,
        "looming_raw": raw, "looming_ma": ma, "looming_kalman": ma + kalman_extra,
        "looming_true": L, "looming_true_focus": Lf})
    for f in ("raw", "ma", "kalman"):
        df[f"error_{f}"] = df[f"looming_{f}"] - L
        df[f"error_focus_{f}"] = df[f"looming_{f}"] - Lf
    return df


def _table(errors, **kw):
    return pd.concat([_run(lens, t, error=errors[lens], **kw) for lens in claims.LENSES for t in (1, 2)],
                     ignore_index=True)


def _verdict(key, table, truth="object"):
    claim = next(c for c in claims.CLAIMS if c.key == key)
    return claims.measure_claim(claim, table, truth)


def test_the_long_lens_claims_follow_the_errors():
    good = _table({"25mm": 0.004, "8mm": -0.03, "4.3mm": -0.05})
    assert _verdict("25mm_much_better", good)[1] == "reproduced"
    assert _verdict("25mm_ma_error_0.005", good)[1] == "reproduced"
    assert _verdict("better_than_area_looming", good)[1] == "reproduced"
    assert _verdict("short_underestimated", good)[1] == "reproduced"
    bad = _table({"25mm": 0.06, "8mm": 0.02, "4.3mm": 0.01})
    v, verdict, reason = _verdict("25mm_much_better", bad)
    assert verdict == "contradicted" and v == pytest.approx(6.0) and "25mm 0.0600" in reason
    assert _verdict("25mm_ma_error_0.005", bad)[1] == "contradicted"
    assert _verdict("short_underestimated", bad)[1] == "contradicted"
    tiny = _table({"25mm": 0.001, "8mm": 0.03, "4.3mm": 0.03})
    assert _verdict("25mm_ma_error_0.005", tiny)[1] == "different form"  # better than the paper's


def test_the_truth_decides_when_the_errors_differ_between_truths():
    t = _table({"25mm": 0.004, "8mm": -0.03, "4.3mm": -0.05})
    # against L_f the same looming errs by L - L_f + error: far from 0.005 for the 25 mm lens
    v_obj = _verdict("25mm_ma_error_0.005", t, "object")[0]
    v_foc = _verdict("25mm_ma_error_0.005", t, "focus")[0]
    assert v_obj == pytest.approx(0.004) and v_foc > 0.02


def test_ma_better_than_kalman_counts_runs():
    t = _table({"25mm": 0.004, "8mm": 0.01, "4.3mm": 0.01}, kalman_extra=0.02)
    assert _verdict("ma_better_than_kalman", t)[:2] == (1.0, "reproduced")
    t = _table({"25mm": 0.004, "8mm": 0.01, "4.3mm": 0.01}, kalman_extra=-0.004)  # the Kalman hits the truth
    assert _verdict("ma_better_than_kalman", t)[1] == "contradicted"


def test_smooth_blur_and_a_blur_that_steps():
    assert _verdict("blur_smooth", _table({k: 0.0 for k in claims.LENSES}))[1] == "reproduced"
    steps = np.linspace(1.0, 5.0, R.size)
    steps[5::4] *= 0.8  # drops of 20 % every fourth frame
    t = pd.concat([_run(lens, 1, blur=steps) for lens in claims.LENSES], ignore_index=True)
    v, verdict, _ = _verdict("blur_smooth", t)
    assert verdict == "contradicted" and v > 0.2


def test_noisy_looming_is_scatter_against_the_truths_size():
    quiet = _table({k: 0.0 for k in claims.LENSES})
    assert _verdict("looming_noisy", quiet)[1] == "contradicted"
    loud = _table({k: 0.0 for k in claims.LENSES}, noise=0.05)
    assert _verdict("looming_noisy", loud)[1] == "reproduced"


def test_a_lens_without_frames_is_not_measured_not_a_number():
    t = _table({"25mm": 0.004, "8mm": -0.03, "4.3mm": -0.05})
    t = t[t["lens"] != "8mm"]
    v, verdict, reason = _verdict("25mm_much_better", t)
    assert math.isnan(v) and verdict == "not measured" and reason


def test_claim_table_has_a_row_per_claim_and_a_column_per_estimator_and_truth():
    t = _table({"25mm": 0.004, "8mm": -0.03, "4.3mm": -0.05})
    both = pd.concat([t.assign(estimator="exact"), t.assign(estimator="hu2006")], ignore_index=True)
    table = claims.claim_table(both)
    assert list(table["claim"]) == [c.key for c in claims.CLAIMS]
    for e in ("hu2006", "exact"):
        for truth in ("object", "focus"):
            assert f"{e}/{truth}" in table and table[f"verdict {e}/{truth}"].isin(claims.VERDICTS).all()
    assert list(table.columns).index("hu2006/object") < list(table.columns).index("exact/object")  # the paper's first
    with pytest.raises(ValueError, match="missing the columns"):
        claims.claim_table(t.drop(columns="blur_valid"))
    with pytest.raises(TypeError, match="pandas DataFrame"):
        claims.claim_table([1, 2])
