"""Figure functions return a figure and the plotted data; save_figure writes PNG and CSV."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from blurlib import plotting  # noqa: E402
from blurlib.analysis import calibrate  # noqa: E402
from blurlib.collision.looming import focus_looming  # noqa: E402
from blurlib.estimate import blur_map  # noqa: E402
from blurlib.simulate.patterns import checkerboard  # noqa: E402


def _results():
    """A small tidy table shaped like experiment.paper_results: blur + c_f ∝ 1/R exactly."""
    rows = []
    rng = np.arange(1000.0, 399.0, -20.0)
    for lens, K, cf in (("25mm", 15000.0, 15.0), ("8mm", 1500.0, 1.5)):
        for test in (1, 2):
            blur = K / rng - cf + 0.5
            df = pd.DataFrame({"lens": lens, "test": test, "focus_mm": 1000.0, "frame": np.arange(rng.size),
                               "range_mm": rng, "blur_mean": blur, "blur_std": 0.01 * blur,
                               "blur_median": blur, "n_valid_blocks": 96, "n_window_blocks": 300,
                               "n_beyond_range": 0, "blur_valid": True})
            df.loc[df.index[-3:], "blur_valid"] = False
            true = np.r_[np.nan, 20.0 / rng[1:]]
            for f, scale in (("raw", 1.3), ("ma", 1.2), ("kalman", 1.1)):
                df[f"looming_{f}"] = scale * true
                df[f"error_{f}"] = df[f"looming_{f}"] - true
            df["looming_true"] = true
            df["looming_true_focus"] = focus_looming(rng, 1000.0)
            for f in ("raw", "ma", "kalman"):
                df[f"error_focus_{f}"] = df[f"looming_{f}"] - df["looming_true_focus"]
            df["sigma_true_px"] = blur
            rows.append(df)
    return pd.concat(rows, ignore_index=True)


FIGS = ["fig03_blur_mean", "fig04_blur_std", "fig05_looming_raw", "fig06_looming_ma",
        "fig07_looming_kalman", "fig08_error_raw", "fig09_error_ma", "fig10_error_kalman"]


@pytest.mark.parametrize("name", FIGS)
def test_per_frame_figures_return_figure_and_data(name):
    res = _results()
    fig, data = getattr(plotting, name)(res)
    assert isinstance(fig, Figure)
    assert isinstance(data, pd.DataFrame) and len(data) > 0
    # invalid frames are left out of the plotted data (an error figure: once per truth)
    per_truth = data.groupby("truth").size() if "truth" in data else pd.Series([len(data)])
    assert (per_truth <= int(res["blur_valid"].sum())).all()
    assert {"lens", "test", "range_mm"} <= set(data.columns)
    assert fig.axes[0].xaxis_inverted()  # approach: range decreasing left to right
    if name.startswith(("fig08", "fig09", "fig10")):  # a row per truth, the axis says what is subtracted
        assert set(data["truth"]) == {"object", "focus"} and len(fig.axes) == 2
        assert "estimate − true" in fig.axes[0].get_ylabel()


@pytest.mark.parametrize("name", FIGS)
def test_per_frame_figures_draw_a_panel_per_estimator(name):
    res = _results()
    both = pd.concat([res.assign(estimator="hu2006"), res.assign(estimator="exact")], ignore_index=True)
    fig, data = getattr(plotting, name)(both)
    one, _ = getattr(plotting, name)(res)
    assert len(fig.axes) == 2 * len(one.axes)
    assert set(data["estimator"]) == {"hu2006", "exact"}
    assert "Hu & de Haan" in fig.axes[0].get_title()  # the paper's estimator first


def test_fig01_blur_circle_zero_at_focus_and_ordered_by_focal_length():
    fig, data = plotting.fig01_circle_of_confusion(ranges_mm=[500.0, 1000.0])
    assert isinstance(fig, Figure) and len(data) == 6
    at = data.set_index(["lens", "range_mm"])["blur_circle_px"]
    assert at[("25mm", 1000.0)] == pytest.approx(0.0, abs=1e-9)
    assert at[("25mm", 500.0)] > at[("8mm", 500.0)] > at[("4.3mm", 500.0)] > 0


def test_fig02_blur_map_data_has_one_row_per_block():
    img = checkerboard(1.5, 24, (240, 320), seed=0)
    bm = blur_map(img)
    fig, data = plotting.fig02_blur_map(img, bm, 0.5)
    assert isinstance(fig, Figure)
    assert len(data) == bm.sigma.size
    assert data["in_window"].any() and not data["in_window"].all()


def test_save_figure_writes_png_and_csv(tmp_path):
    fig, data = plotting.fig03_blur_mean(_results())
    png, csv = plotting.save_figure(fig, data, "fig03_blur_mean", tmp_path / "new")
    assert png.name == "fig03_blur_mean.png" and png.stat().st_size > 1000
    back = pd.read_csv(csv)
    assert list(back.columns) == list(data.columns) and len(back) == len(data)


def test_save_figure_rejects_bad_name(tmp_path):
    fig, data = plotting.fig03_blur_mean(_results())
    with pytest.raises(ValueError, match="figNN"):
        plotting.save_figure(fig, data, "blur", tmp_path)


def test_fig15_plots_a_corrected_table():
    # plotting only consumes the table of blurlib.analysis.calibrate.corrected_results
    res = _results()
    cor = calibrate.corrected_results(res, calibrate.calibrate_focus_offset(res))
    fig, data = plotting.fig15_looming_corrected(cor)
    assert isinstance(fig, Figure) and len(data) == int(cor["blur_valid"].sum())
    assert {"looming_ma", "looming_true", "looming_true_focus"} <= set(data.columns)


def test_plotting_no_longer_holds_the_calibration():
    assert not hasattr(plotting, "calibrate_focus_offset")
    assert not hasattr(plotting, "corrected_results")


def test_error_table_columns():
    summ = pd.DataFrame({"lens": ["a", "a", "a"], "test": 1, "filter": ["kalman", "raw", "ma"],
                         "mean_abs_error": [3.0, 1.0, 2.0]})
    t = plotting.error_table(summ)
    assert list(t.columns) == ["raw", "ma", "kalman"] and t.loc["a", "ma"] == 2.0


def _real_tables():
    z = np.arange(20.0, -96.0, -1.0)
    r = z + 106.1
    d = np.abs(1 / r - 1 / 56.0)
    blur = pd.concat([pd.DataFrame({"sequence": s, "frame": np.arange(z.size), "z_mm": z, "range_mm": r,
                                    "blur_mean": 180 * d + 0.5, "blur_median": 170 * d + 0.5,
                                    "blur_std": 0.1, "n_valid_blocks": 20, "defocus_per_mm": d})
                      for s in ("img1", "img2")], ignore_index=True)
    return blur


def test_fig12_real_blur_vs_range_returns_the_plotted_rows():
    blur = _real_tables()
    model = pd.DataFrame({"range_mm": [20.0, 56.0, 120.0], "blur_px": [1.0, 0.0, 1.0]})
    fig, data = plotting.fig12_real_blur_vs_range(blur, model, focus_mm=56.0)
    assert isinstance(fig, Figure) and len(data) == len(blur)
    assert {"sequence", "blur_mean_px", "blur_median_px", "defocus_per_mm"} <= set(data.columns)
    with pytest.raises(ValueError, match="blur"):
        plotting.fig12_real_blur_vs_range(blur.drop(columns="defocus_per_mm"))


def test_fig13_and_fig14_real_figures():
    near = _real_tables().query("z_mm <= -52").reset_index(drop=True)
    loom = pd.concat([near.assign(form=f, offset_px=o, looming_true=1 / near["range_mm"],
                                  looming_raw=1.0 / near["range_mm"], looming_ma=1.0 / near["range_mm"],
                                  looming_kalman=1.0 / near["range_mm"])
                      for f, o in (("paper", 0.0), ("finite", 3.0))], ignore_index=True)
    fig, data = plotting.fig13_real_looming(loom)
    assert len(fig.axes) == 2 and len(data) == len(loom) and fig.axes[0].xaxis_inverted()
    ranges = near.assign(range_est_mm=near["range_mm"] * 1.02, rel_error=0.02)
    fig, data = plotting.fig14_real_range_from_blur(ranges, title="t", calibration="img1")
    assert {"range_true_mm", "range_est_mm", "rel_error", "blur_mean_px"} <= set(data.columns)
    assert np.allclose(data["rel_error"], 0.02)


def test_fig11_real_blur_maps_one_row_per_block_and_frame():
    imgs = [checkerboard(s, 24, (240, 320), seed=0) for s in (1.0, 2.0)]
    bms = [blur_map(i) for i in imgs]
    fig, data = plotting.fig11_real_blur_maps(imgs, bms, [0.0, -10.0], [106.1, 96.1], 0.5)
    assert isinstance(fig, Figure) and len(data) == sum(b.sigma.size for b in bms)
    assert set(data["z_mm"]) == {0.0, -10.0} and data["in_window"].any()
    with pytest.raises(ValueError, match="same non-zero length"):
        plotting.fig11_real_blur_maps(imgs, bms[:1], [0.0], [1.0])


def test_fig15_shows_the_looming_forms_side_by_side():
    res = _results()
    forms = {"paper": res,
             "finite focus": calibrate.corrected_results(res, calibrate.calibrate_focus_offset(res)),
             "corrected": calibrate.quadrature_results(res, calibrate.calibrate_quadrature(res))}
    fig, data = plotting.fig15_looming_corrected(forms, ylim=(-0.02, 0.3))
    assert len(fig.axes) == 3 and all(a.xaxis_inverted() for a in fig.axes)
    assert list(dict.fromkeys(data["form"])) == list(forms)
    assert len(data[data["form"] == "corrected"]) == int(forms["corrected"]["blur_valid"].sum())
    with pytest.raises(TypeError, match="corrected"):
        plotting.fig15_looming_corrected([res])
