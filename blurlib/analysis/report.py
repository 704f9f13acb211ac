"""The reproduction's command line and summary table: looming error per lens, test, filter, method.

The last stage of the data flow (``experiment -> calibrate -> report``): it renders the
approach sequences (:func:`blurlib.analysis.experiment.make_data`), reads the per-frame tables of
:func:`blurlib.analysis.experiment.paper_results`, applies the corrections of :mod:`blurlib.analysis.calibrate`
and writes ``figures/summary.csv``. ``make data`` and ``make figures`` run it::

    blurlib dev make-data --out data/synthetic
    blurlib dev summary --data data/synthetic --figures figures
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .calibrate import calibrate_focus_offset, calibrate_quadrature, corrected_results, quadrature_results
from .experiment import PAPER, TRUTHS, ApproachConfig, paper_results_by_estimator, summarise


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """Looming errors of every method, against both truths, one row per method x truth x lens x test x filter.

    Parameters
    ----------
    results : pandas.DataFrame
        Per-frame table of :func:`blurlib.analysis.experiment.paper_results` (with
        ``focus_mm`` given, so that it holds the focus-referenced truth), or of
        :func:`blurlib.analysis.experiment.paper_results_by_estimator` (an ``estimator``
        column: each estimator's runs are summarised on their own; the paper's, ``hu2006``, in
        the paper's form only, since the calibrated forms need a blur that follows the thin
        lens, which its closed form's ceiling does not).

    Returns
    -------
    pandas.DataFrame
        :func:`blurlib.analysis.experiment.summarise` rows (column ``estimator``, ``exact``
        when ``results`` has none; ``truth``: ``object`` for ``v / R``, ``focus`` for the
        focus-referenced L_f) for ``method="paper"`` (the paper's ``L = dc / c``),
        ``method="finite_focus"`` (``L = dc / (c + c_f)`` with ``c_f`` from a per-run
        straight-line fit of blur against 1 / range) and ``method="corrected"`` (the same
        form on the defocus part ``c = sqrt(sigma^2 - sigma0^2)``, with ``sigma0`` and
        ``c_f = K / R_f`` from a per-run fit of the floor in quadrature,
        :func:`blurlib.analysis.calibrate.calibrate_quadrature`; docs/theory.md, "The
        corrected form").
    """
    by = results.groupby("estimator", sort=False) if "estimator" in results else [("exact", results)]
    parts = []
    for estimator, res in by:
        res = res.drop(columns="estimator", errors="ignore").reset_index(drop=True)
        # the paper's estimator gets the paper's form only: the calibrated forms fit the blur of
        # an estimator that reads the truth, which its ceiling does not (the fits fail, NaN)
        forms = looming_forms(res) if estimator == "exact" else {"paper": res}
        for method, t in forms.items():
            for truth in TRUTHS:
                parts.append(summarise(t, method, truth).assign(estimator=estimator))
    out = pd.concat(parts, ignore_index=True)
    return out[["estimator"] + [c for c in out.columns if c != "estimator"]]


def looming_forms(results: pd.DataFrame, *, ma_window: int = 15, ma_mode: str = "centred") -> dict:
    """The per-frame table of every looming form: ``{"paper", "finite_focus", "corrected"}``.

    Parameters
    ----------
    results : pandas.DataFrame
        Per-frame table of :func:`blurlib.analysis.experiment.paper_results` (the paper's form).
    ma_window, ma_mode
        Moving average of the recomputed forms (:func:`blurlib.collision.filters.moving_average`).

    Returns
    -------
    dict of str to pandas.DataFrame
        ``results`` itself, :func:`blurlib.analysis.calibrate.corrected_results` with the per-run line
        offsets and :func:`blurlib.analysis.calibrate.quadrature_results` with the per-run quadrature
        fits, in that order.
    """
    kw = {"ma_window": ma_window, "ma_mode": ma_mode}
    return {"paper": results,
            "finite_focus": corrected_results(results, calibrate_focus_offset(results), **kw),
            "corrected": quadrature_results(results, calibrate_quadrature(results), **kw)}


def perfect_cue_results(results: pd.DataFrame, *, ma_window: int = 15, ma_mode: str = "centred") -> pd.DataFrame:
    """The looming columns recomputed from a perfect cue: what the filters alone cost.

    Each run's blur is replaced by ``1 / range_mm`` (a cue exactly proportional to the
    inverse range, whose raw looming equals the true looming) on the same valid frames, so
    :func:`blurlib.analysis.experiment.summarise` of the result is the floor no blur measurement or
    calibration can go below: the moving average's own error (a centred window over a curved
    truth, shrinking at the end of the approach) and the Kalman filter's.

    Parameters
    ----------
    results : pandas.DataFrame
        Per-frame table of :func:`blurlib.analysis.experiment.paper_results`.
    ma_window, ma_mode
        Moving average (:func:`blurlib.collision.filters.moving_average`).

    Returns
    -------
    pandas.DataFrame
        Same rows and columns as ``results``, looming and error columns replaced.
    """
    from .experiment import looming_table

    cols = ["frame", "range_mm", "blur_mean", "n_valid_blocks", "n_window_blocks", "n_beyond_range"]
    missing = [c for c in ["lens", "test"] + cols if c not in results]
    if missing:
        raise ValueError(f"results is missing the columns {missing} (expected paper_results' table)")
    parts = []
    for _, g in results.groupby(["lens", "test"], sort=False):
        g = g.reset_index(drop=True)
        cue = g[cols].assign(blur_mean=1000.0 / g["range_mm"])
        tab = looming_table(cue, ma_window=ma_window, ma_mode=ma_mode, focus_mm=1000.0)
        out = g.copy()
        for col in tab.columns.difference(cols):
            out[col] = tab[col].to_numpy()
        parts.append(out)
    return pd.concat(parts, ignore_index=True)


def looming_ratio_table(forms: dict, edges_mm=(1000.0, 900.0, 800.0, 700.0, 600.0, 500.0, 400.0,
                                               300.0, 200.0), column: str = "looming_ma") -> pd.DataFrame:
    """How much faster than the truth each form's looming rises: median ``L / L_true`` per range band.

    Parameters
    ----------
    forms : dict of str to pandas.DataFrame
        ``{form: per-frame table}`` (:func:`looming_forms`), with ``lens``, ``range_mm``,
        ``blur_valid``, ``looming_true`` and ``column``.
    edges_mm : sequence of float
        Band edges (mm), decreasing or increasing; a band holds ``lo < range_mm <= hi``.
    column : str
        The looming column (default the moving average).

    Returns
    -------
    pandas.DataFrame
        ``form``, ``lens``, ``band`` (``"hi-lo mm"``), ``ratio`` (median over the valid frames
        of every test, NaN without one), ``n_frames``.
    """
    if not isinstance(forms, dict) or not forms:
        raise TypeError(f"forms must be a non-empty dict of DataFrames, got {type(forms).__name__}")
    edges = sorted(float(e) for e in edges_mm)
    if len(edges) < 2:
        raise ValueError(f"edges_mm must hold at least two band edges (mm), got {edges_mm!r}")
    labels = [f"{hi:g}-{lo:g} mm" for lo, hi in zip(edges[:-1], edges[1:])]
    rows = []
    for form, t in forms.items():
        missing = [c for c in ("lens", "range_mm", "blur_valid", "looming_true", column) if c not in t]
        if missing:
            raise ValueError(f"forms[{form!r}] is missing the columns {missing}")
        v = t[t["blur_valid"].astype(bool)]
        band = pd.cut(v["range_mm"], edges, labels=labels)
        ratio = v[column] / v["looming_true"]
        for (lens, b), r in ratio.groupby([v["lens"], band], sort=False, observed=False):
            r = r[r.notna()]
            rows.append({"form": form, "lens": lens, "band": str(b),
                         "ratio": float(r.median()) if len(r) else float("nan"), "n_frames": int(len(r))})
    out = pd.DataFrame(rows)
    out["band"] = pd.Categorical(out["band"], categories=labels[::-1], ordered=True)
    return out.sort_values(["form", "lens", "band"], kind="stable").reset_index(drop=True)


def write_summary(data_root="data/synthetic", figures="figures",
                  config: ApproachConfig = PAPER) -> pd.DataFrame:
    """Compute :func:`summary_table` on the rendered approaches (both estimators) and write ``summary.csv``.

    Parameters
    ----------
    data_root : str or path
        Folder of the rendered sequences (``make data``).
    figures : str or path
        Output folder; ``summary.csv`` is written there.
    config : ApproachConfig
        The experiment the sequences were rendered with.

    Returns
    -------
    pandas.DataFrame
        The table written.
    """
    summ = summary_table(paper_results_by_estimator(config, data_root))
    out = Path(figures)
    out.mkdir(parents=True, exist_ok=True)
    summ.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    return summ
