"""blurlib.analysis.report: the looming forms of the summary and the ratio table (synthetic tables)."""

import numpy as np
import pandas as pd
import pytest

from blurlib.analysis import calibrate, report


def _runs():
    """A tidy table like experiment.paper_results: thin-lens blur, floor in quadrature."""
    rows = []
    r = np.arange(1000.0, 199.0, -20.0)
    for lens, K in (("25mm", 7734.0), ("50mm", 31752.0)):
        for test in (1, 2):
            sigma = np.sqrt(0.49**2 + (K * calibrate.defocus(r, 1000.0)) ** 2)
            df = pd.DataFrame({"lens": lens, "test": test, "frame": np.arange(r.size), "range_mm": r,
                               "focus_mm": 1000.0, "blur_mean": sigma, "blur_std": 0.1, "blur_median": sigma,
                               "n_valid_blocks": 30, "n_window_blocks": 300, "n_beyond_range": 0})
            rows.append(df)
    from blurlib.analysis.experiment import looming_table

    return pd.concat([looming_table(g.drop(columns=["lens", "test", "focus_mm"]).reset_index(drop=True),
                                    focus_mm=1000.0)
                      .assign(lens=g["lens"].iloc[0], test=g["test"].iloc[0], focus_mm=1000.0)
                      for g in rows], ignore_index=True)


def test_looming_forms_and_summary_rows():
    res = _runs()
    forms = report.looming_forms(res)
    assert list(forms) == ["paper", "finite_focus", "corrected"]
    summ = report.summary_table(res)
    assert set(summ["method"]) == set(forms) and len(summ) == 3 * 2 * 2 * 2 * 3  # methods, truths, lenses, tests, filters
    assert set(summ["truth"]) == {"object", "focus"} and set(summ["estimator"]) == {"exact"}
    obj = summ[(summ["filter"] == "raw") & (summ["truth"] == "object")]
    ma = obj.groupby("method")["mean_abs_error"].max()
    assert ma["corrected"] < 1e-6 < ma["finite_focus"] < ma["paper"]  # exact for an exact blur
    # the paper's dc / c measures the focus-referenced looming, less the floor's share: closer
    # to L_f than to the object's looming, and below L_f (the floor only pulls it down)
    foc = summ[(summ["filter"] == "raw") & (summ["truth"] == "focus") & (summ["method"] == "paper")]
    assert foc["mean_abs_error"].max() < obj[obj["method"] == "paper"]["mean_abs_error"].min()
    assert (foc["mean_error"] < 0).all()
    # a table of two estimators is summarised per estimator, the paper's in the paper's form only
    both = pd.concat([res.assign(estimator="exact"), res.assign(estimator="hu2006")], ignore_index=True)
    two = report.summary_table(both)
    assert two.groupby("estimator").size().to_dict() == {"exact": len(summ), "hu2006": len(summ) // 3}
    assert set(two.loc[two["estimator"] == "hu2006", "method"]) == {"paper"}


def test_looming_ratio_table_paper_form_rises_faster_near_focus():
    forms = report.looming_forms(_runs())
    t = report.looming_ratio_table({k: forms[k] for k in ("paper", "corrected")},
                                   edges_mm=(1000.0, 800.0, 500.0, 200.0), column="looming_raw")
    assert list(t.columns) == ["form", "lens", "band", "ratio", "n_frames"]
    assert list(t["band"].cat.categories) == ["1000-800 mm", "800-500 mm", "500-200 mm"]
    cor = t[t["form"] == "corrected"]
    np.testing.assert_allclose(cor["ratio"], 1.0, rtol=1e-6)
    paper = t[t["form"] == "paper"].set_index(["lens", "band"])["ratio"]
    # the thin lens: L_b / L = R_f/(R_f - R) c^2/(c^2 + sigma0^2), largest next to focus
    assert paper[("50mm", "1000-800 mm")] > paper[("50mm", "800-500 mm")] > paper[("50mm", "500-200 mm")] > 1
    assert paper[("50mm", "1000-800 mm")] > paper[("25mm", "1000-800 mm")]  # the floor hides less
    with pytest.raises(TypeError, match="forms"):
        report.looming_ratio_table([forms["paper"]])
    with pytest.raises(ValueError, match="edges_mm"):
        report.looming_ratio_table(forms, edges_mm=(1000.0,))


def test_paper_form_bias_thin_lens_factors():
    t = calibrate.paper_form_bias(["25mm", "50mm"], [900.0, 500.0])
    # finite-focus factor R_f/(R_f - R): 10 at 900 mm and 2 at 500 mm, for every lens
    np.testing.assert_allclose(t["finite_focus_factor"], [10.0, 2.0, 10.0, 2.0], rtol=1e-12)
    np.testing.assert_allclose(t["paper_ratio"], t["finite_focus_factor"] * t["floor_factor"], rtol=1e-12)
    by = t.set_index(["lens", "range_mm"])
    # hand-worked: 50 mm at 500 mm, sigma = 31752 (1/500 - 1/1000) = 31.75 px; 30 px near 514 mm
    assert by.loc[("50mm", 500.0), "defocus_px"] == pytest.approx(31.75, abs=0.01)
    assert by.loc[("50mm", 500.0), "max_range_mm"] == pytest.approx(1 / (1e-3 + np.sqrt(30**2 - 0.4933**2) / 31751.7),
                                                                     rel=1e-4)
    assert by.loc[("25mm", 900.0), "floor_factor"] < by.loc[("50mm", 900.0), "floor_factor"] < 1


def test_perfect_cue_results_is_the_filters_own_error():
    res = _runs()
    perfect = report.perfect_cue_results(res)
    assert len(perfect) == len(res) and (perfect["blur_valid"] == res["blur_valid"]).all()
    ok = perfect["error_raw"].notna()
    assert np.abs(perfect.loc[ok, "error_raw"]).max() < 1e-12  # a perfect cue, raw
    from blurlib.collision import filters

    r = np.arange(1000.0, 199.0, -20.0)
    L = 20.0 / r
    L[0] = np.nan
    ma = filters.moving_average(L, 15, mode="centred")  # an independent route
    g = perfect[(perfect["lens"] == "25mm") & (perfect["test"] == 1)]
    np.testing.assert_allclose(g["error_ma"].to_numpy()[1:], (ma - L)[1:], atol=1e-12)
    assert 0.001 < np.nanmean(np.abs(ma - L)) < 0.005  # the centred MA of a curved truth
