"""Tables (issue 15.4): every figure function checks its table before drawing; a missing
column is named together with the columns that were given."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from blurlib import plotting  # noqa: E402
from blurlib.estimate import blur_map  # noqa: E402
from blurlib.simulate.patterns import checkerboard  # noqa: E402

RNG = np.arange(1000.0, 799.0, -20.0)


def _results():
    n = RNG.size
    true = np.r_[np.nan, 20.0 / RNG[1:]]
    return pd.DataFrame({"lens": "25mm", "test": 1, "frame": np.arange(n), "range_mm": RNG,
                         "blur_mean": 5000 / RNG, "blur_std": 0.1, "blur_valid": True,
                         "looming_raw": true, "looming_ma": true, "looming_kalman": true,
                         "error_raw": 0.0, "error_ma": 0.0, "error_kalman": 0.0,
                         "looming_true": true})


def _cues():
    d = _results()[["lens", "test", "frame", "range_mm", "looming_true"]].copy()
    for f in ("blur_paper", "blur_finite", "scale", "area"):
        d[f] = d["looming_true"]
    return d


def _logs():
    d = _results()[["lens", "range_mm", "looming_true", "looming_ma"]].copy()
    d["ma_window"], d["cue"] = 5, "blur"
    return d


def _stops():
    return pd.DataFrame({"lens": ["25mm"], "ma_window": [5], "cue": ["blur"], "stopped": [True],
                         "stop_range_mm": [820.0]})


# (figure, the arguments, which argument is the table, its columns that the figure needs)
PER_FRAME = {name: col for name, col in [
    ("fig03_blur_mean", "blur_mean"), ("fig04_blur_std", "blur_std"),
    ("fig05_looming_raw", "looming_raw"), ("fig06_looming_ma", "looming_ma"),
    ("fig07_looming_kalman", "looming_kalman"), ("fig08_error_raw", "error_raw"),
    ("fig09_error_ma", "error_ma"), ("fig10_error_kalman", "error_kalman"),
    ("fig15_looming_corrected", "looming_ma")]}
TRUTH = {"fig05_looming_raw", "fig06_looming_ma", "fig07_looming_kalman", "fig15_looming_corrected"}
CASES = [(name, lambda t: (t,), _results, ["lens", "test", "frame", "range_mm", col]
          + (["looming_true"] if name in TRUTH else []), 0) for name, col in PER_FRAME.items()]
CASES += [
    ("fig16_looming_cues", lambda t: (t, ["25mm"]), _cues,
     ["lens", "test", "frame", "range_mm", "looming_true", "blur_paper", "blur_finite", "scale", "area"], 0),
    ("fig17_closed_loop", lambda t: (t, _stops(), ["25mm"], 5, 20.0, 400.0), _logs,
     ["lens", "ma_window", "cue", "range_mm", "looming_true", "looming_ma"], 0),
    ("fig17_closed_loop", lambda t: (_logs(), t, ["25mm"], 5, 20.0, 400.0), _stops,
     ["lens", "ma_window", "cue", "stopped", "stop_range_mm"], 1),
    ("error_table", lambda t: (t,), lambda: pd.DataFrame(
        {"lens": ["25mm"], "filter": ["ma"], "mean_abs_error": [0.01]}), ["lens", "filter", "mean_abs_error"], 0),
]
IDS = [f"{c[0]}-{'stops' if c[4] else 'table'}" for c in CASES]


@pytest.mark.parametrize("name,args,table,needed,_", CASES, ids=IDS)
def test_figures_name_each_missing_column_and_the_columns_given(name, args, table, needed, _):
    func = getattr(plotting, name)
    full = table()
    out = func(*args(full))  # the full table draws
    plt.close("all")
    assert out is not None
    for col in needed:
        cut = full.drop(columns=[col])
        before = plt.get_fignums()
        with pytest.raises(ValueError, match=rf"must have columns \['{col}'\], got columns \[.*'{cut.columns[0]}'"):
            func(*args(cut))
        assert plt.get_fignums() == before  # checked before a figure was opened
    with pytest.raises(TypeError, match="must be a pandas.DataFrame, got dict"):
        func(*args(full.to_dict()))


@pytest.mark.parametrize("name", list(PER_FRAME) + ["fig16_looming_cues"])
def test_figures_refuse_an_empty_table(name):
    t = _cues() if name == "fig16_looming_cues" else _results()
    args = (t.iloc[:0], ["25mm"]) if name == "fig16_looming_cues" else (t.iloc[:0],)
    with pytest.raises(ValueError, match="has no rows"):
        getattr(plotting, name)(*args)


def test_select_and_blur_map_figures_check_their_inputs():
    with pytest.raises(ValueError, match=r"must have columns \['lens'\]"):
        plotting.select(pd.DataFrame({"test": [1]}), lenses=["25mm"])
    img = checkerboard(1.5, 16, (64, 64), seed=0)
    with pytest.raises(TypeError, match="bmap must be a blurlib.BlurMap"):
        plotting.fig02_blur_map(img, img)
    with pytest.raises(TypeError, match="bmaps must hold blurlib.BlurMap objects, got ndarray at index 1"):
        plotting.fig11_real_blur_maps([img, img], [blur_map(img), img], [0, 1], [100, 99])
