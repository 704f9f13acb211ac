"""The paper's findings, claim by claim: the number our data gives, and a verdict computed from it.

Each :class:`Claim` is one finding the paper states (its words, short), a measurement on
the experiment's per-frame table (:func:`blurlib.analysis.experiment.paper_results_by_estimator`:
both estimators, both truths; the figure CSVs of figures 3-10 hold the same numbers), and a
rule that turns the measurement into a verdict:

* ``reproduced``: the finding holds as the paper states it;
* ``different form``: what the paper describes is there, but not as stated (for example only
  in the relative spread, or only for one of the lenses it names);
* ``contradicted``: the data say otherwise.

A claim about blur (not looming) has one number per estimator and the same for both truths.
Where a claim cannot be measured on a table (no valid frame of a lens), its number is NaN
and its verdict ``not measured``, with the reason. The rules are the paper's words made
measurable; their thresholds are stated in each claim's ``rule`` and never fitted to the
data (docs/theory.md, "Two readings of the truth", says why the truth decides several).

:func:`claim_table` is what notebook 00 shows and writes to ``figures/claims.csv``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from .experiment import ESTIMATOR_LABELS, TRUTHS

__all__ = ["Claim", "CLAIMS", "VERDICTS", "claim_table", "measure_claim"]

#: The verdicts a claim can get.
VERDICTS = ("reproduced", "different form", "contradicted", "not measured")
#: The paper's lenses, long to short.
LENSES = ("25mm", "8mm", "4.3mm")
#: The paper's 25 mm moving-average error, and "around" it: within a factor of two.
PAPER_MA_ERROR = 0.005
#: Raviv & Joarder's area looming error the paper compares with (its section 5).
AREA_LOOMING_ERROR = 0.01


@dataclass(frozen=True)
class Claim:
    """One finding of the paper and how it is measured.

    Attributes
    ----------
    key : str
        Short identifier (the row of ``claims.csv``).
    paper_says : str
        The paper's words, short.
    measure : str
        What the number is, in words, with its unit.
    rule : str
        How the number becomes a verdict.
    evaluate : callable
        ``evaluate(results, truth) -> (value, verdict, reason)`` on one estimator's rows of the
        per-frame table; ``truth`` is ``"object"`` or ``"focus"``.
    uses_truth : bool
        Whether the number depends on the truth (looming errors do, blur does not).
    """

    key: str
    paper_says: str
    measure: str
    rule: str
    evaluate: Callable
    uses_truth: bool = True


# --- measurements on one estimator's per-frame table ------------------------------------------
def _valid(results: pd.DataFrame, lens: str) -> pd.DataFrame:
    g = results[results["lens"] == lens]
    return g[g["blur_valid"].astype(bool)] if "blur_valid" in g else g


def _error_col(truth: str, filt: str) -> str:
    return TRUTHS[truth].format(filt)


def _mae(results, lens, truth, filt="ma") -> float:
    e = _valid(results, lens)[_error_col(truth, filt)].dropna()
    return float(e.abs().mean()) if len(e) else math.nan


def _bias(results, lens, truth, filt="ma") -> float:
    e = _valid(results, lens)[_error_col(truth, filt)].dropna()
    return float(e.mean()) if len(e) else math.nan


def _missing(value, reason="no valid frame") -> tuple:
    return math.nan, "not measured", reason


def _smooth(results, truth):
    # blur grows smoothly: the share of steps (valid consecutive frames, nearer than focus)
    # where the mean blur falls by more than 5 % while the object approaches
    shares = []
    for lens in LENSES:
        for _, g in _valid(results, lens).groupby("test"):
            g = g[g["range_mm"] < g["focus_mm"]].sort_values("range_mm", ascending=False)
            b = g["blur_mean"].to_numpy(float)
            if b.size > 2:
                shares.append(float(np.mean(b[1:] < 0.95 * b[:-1])))
    if not shares:
        return _missing(None)
    v = max(shares)
    verdict = "reproduced" if v <= 0.05 else ("different form" if v <= 0.2 else "contradicted")
    return v, verdict, f"worst run: {100 * v:.0f} % of its steps drop the blur by more than 5 %"


def _fastest(results, truth):
    # the 25 mm blur advances fastest: blur gained from focus to 600 mm, per lens (px)
    gain = {}
    for lens in LENSES:
        g = _valid(results, lens)
        near = g[(g["range_mm"] <= 620) & (g["range_mm"] >= 580)]["blur_mean"]
        far = g[g["range_mm"] >= 980]["blur_mean"]
        gain[lens] = float(near.mean() - far.mean()) if len(near) and len(far) else math.nan
    if any(math.isnan(v) for v in gain.values()):
        return _missing(None, "a lens has no valid frame near 1000 mm or 600 mm")
    order = sorted(gain, key=gain.get, reverse=True)
    v = gain["25mm"] / max(gain["8mm"], gain["4.3mm"], 1e-12)
    verdict = "reproduced" if order[0] == "25mm" and v >= 2 else ("different form" if order[0] == "25mm" else "contradicted")
    return v, verdict, f"gain 1000 -> 600 mm: " + ", ".join(f"{k} {gain[k]:.2f} px" for k in LENSES)


def _spread_at_sharpest(results, truth):
    # the spread is largest where the image is sharpest and decays: std of the block blur in
    # the five frames nearest focus over that in the five nearest the wall, median over runs;
    # the same of the relative spread (std / mean) decides "different form"
    ratios, rel = [], []
    for lens in LENSES:
        for _, g in _valid(results, lens).groupby("test"):
            g = g.sort_values("range_mm", ascending=False)
            if len(g) < 10:
                continue
            a, b = g.head(5), g.tail(5)
            ratios.append(float(a["blur_std"].mean() / b["blur_std"].mean()))
            rel.append(float((a["blur_std"] / a["blur_mean"]).mean() / (b["blur_std"] / b["blur_mean"]).mean()))
    if not ratios:
        return _missing(None)
    v, vr = float(np.median(ratios)), float(np.median(rel))
    verdict = "reproduced" if v > 1.5 else ("different form" if vr > 1.5 else "contradicted")
    return v, verdict, f"std near focus / near the wall: {v:.2f} (relative spread: {vr:.2f}), median over runs"


def _hard_to_focus(results, truth):
    # the 4.3 mm lens does not start at its lowest blur: (first blur - lowest) / lowest, the
    # largest over its tests; the other lenses' for comparison
    def excess(lens):
        out = []
        for _, g in _valid(results, lens).groupby("test"):
            g = g.sort_values("range_mm", ascending=False)
            if len(g):
                out.append(float(g["blur_mean"].iloc[0] / g["blur_mean"].min() - 1.0))
        return max(out) if out else math.nan
    short, long_ = excess("4.3mm"), excess("25mm")
    if math.isnan(short):
        return _missing(None)
    verdict = "reproduced" if short >= 0.1 and short > long_ else ("different form" if short > 0.02 else "contradicted")
    return short, verdict, f"4.3 mm starts {100 * short:.1f} % above its lowest blur (25 mm: {100 * long_:.1f} %)"


def _noisy(results, truth):
    # raw looming is very noisy: its frame-to-frame scatter about the moving average, mean
    # |raw - MA|, over the size of the truth it measures, mean |L_true| (median over runs)
    col = "looming_true" if truth == "object" else "looming_true_focus"
    q = []
    for lens in LENSES:
        for _, g in _valid(results, lens).groupby("test"):
            d = (g["looming_raw"] - g["looming_ma"]).abs()
            size = g[col].abs()
            m = d.notna() & size.notna()
            if m.sum() >= 5:
                q.append(float(d[m].mean() / size[m].mean()))
    if not q:
        return _missing(None)
    v = float(np.median(q))
    verdict = "reproduced" if v >= 0.5 else ("different form" if v >= 0.2 else "contradicted")
    return v, verdict, f"raw looming's scatter about its moving average / the truth's size: {v:.2f} (median over runs)"


def _long_lens_best(results, truth):
    # the 25 mm lens is much better: its moving-average error over the better of the two others
    m = {lens: _mae(results, lens, truth) for lens in LENSES}
    if any(math.isnan(v) for v in m.values()):
        return _missing(None)
    v = m["25mm"] / min(m["8mm"], m["4.3mm"])
    verdict = "reproduced" if v <= 0.5 else ("different form" if v < 1.0 else "contradicted")
    return v, verdict, "MA error " + ", ".join(f"{k} {m[k]:.4f}" for k in LENSES)


def _short_underestimated(results, truth):
    # the shorter lenses underestimate: signed moving-average bias over its mean absolute
    # error (-1: always below the truth), the worse of the two short lenses
    b = {lens: _bias(results, lens, truth) / _mae(results, lens, truth) for lens in ("8mm", "4.3mm")}
    if any(math.isnan(v) for v in b.values()):
        return _missing(None)
    v = max(b.values())
    verdict = "reproduced" if v <= -0.5 else ("different form" if min(b.values()) <= -0.5 else "contradicted")
    return v, verdict, "bias / MA error: " + ", ".join(f"{k} {b[k]:.2f}" for k in b)


def _not_linear(results, truth):
    # the short lenses' error is not linear in range: R^2 of a straight-line fit of the MA
    # error against range, the better of the two short lenses
    r2 = []
    col = _error_col(truth, "ma")
    for lens in ("8mm", "4.3mm"):
        g = _valid(results, lens)[["range_mm", col]].dropna()
        if len(g) < 5 or np.ptp(g[col]) == 0:
            continue
        c = np.corrcoef(g["range_mm"], g[col])[0, 1]
        r2.append(float(c * c))
    if not r2:
        return _missing(None)
    v = max(r2)
    verdict = "reproduced" if v < 0.8 else ("different form" if min(r2) < 0.8 else "contradicted")
    return v, verdict, f"R^2 of a line through the MA error vs range: best short lens {v:.2f}"


def _ma_beats_kalman(results, truth):
    # the moving average is better than the Kalman filter: the share of lens x test runs where it is
    wins, n = 0, 0
    for lens in LENSES:
        for _, g in _valid(results, lens).groupby("test"):
            a = g[_error_col(truth, "ma")].dropna().abs().mean()
            k = g[_error_col(truth, "kalman")].dropna().abs().mean()
            if np.isfinite(a) and np.isfinite(k):
                wins += int(a < k)
                n += 1
    if not n:
        return _missing(None)
    v = wins / n
    verdict = "reproduced" if v >= 0.75 else ("different form" if v >= 0.5 else "contradicted")
    return v, verdict, f"moving average better in {wins} of {n} runs"


def _noise_near_sharpest(results, truth):
    # the worst noise is near the sharpest image: |raw - moving average| (looming, 1/frame)
    # in the third of the valid frames nearest focus over the third nearest the wall
    q = []
    for lens in LENSES:
        for _, g in _valid(results, lens).groupby("test"):
            g = g.sort_values("range_mm", ascending=False)
            d = (g["looming_raw"] - g["looming_ma"]).abs().dropna()
            k = len(d) // 3
            if len(d) >= 9 and d.iloc[-k:].mean() > 0:
                q.append(float(d.iloc[:k].mean() / d.iloc[-k:].mean()))
    if not q:
        return _missing(None)
    v = float(np.median(q))
    verdict = "reproduced" if v > 1.5 else ("different form" if v > 1.0 else "contradicted")
    return v, verdict, f"noise near focus / near the wall: {v:.2f} (median over runs)"


def _decrease_at_close_range(results, truth):
    # looming falls at close range, clearest for 25 mm: the 25 mm moving-average looming at
    # its nearest valid frames (the last 100 mm) over its peak, while the truth rises there
    out = {}
    for lens in LENSES:
        g = _valid(results, lens).dropna(subset=["looming_ma"])
        if len(g) < 5:
            out[lens] = math.nan
            continue
        end = g[g["range_mm"] <= g["range_mm"].min() + 100]["looming_ma"].mean()
        out[lens] = float(end / g["looming_ma"].max())
    if math.isnan(out["25mm"]):
        return _missing(None)
    v = out["25mm"]
    others = [out[k] for k in ("8mm", "4.3mm") if not math.isnan(out[k])]
    if v < 0.8:
        verdict = "reproduced" if all(v <= o for o in others) else "different form"
    else:
        verdict = "contradicted"
    return v, verdict, "end / peak of MA looming: " + ", ".join(f"{k} {out[k]:.2f}" for k in LENSES)


def _about_0005(results, truth):
    v = _mae(results, "25mm", truth)
    if math.isnan(v):
        return _missing(None)
    verdict = "reproduced" if PAPER_MA_ERROR / 2 <= v <= 2 * PAPER_MA_ERROR else (
        "different form" if v < PAPER_MA_ERROR / 2 else "contradicted")
    return v, verdict, f"25 mm MA error {v:.4f} (paper: about {PAPER_MA_ERROR})"


def _beats_area_looming(results, truth):
    v = _mae(results, "25mm", truth)
    if math.isnan(v):
        return _missing(None)
    verdict = "reproduced" if v < AREA_LOOMING_ERROR else "contradicted"
    return v, verdict, f"25 mm MA error {v:.4f} against area looming's {AREA_LOOMING_ERROR} in the literature"


#: The findings, in the order of the paper.
CLAIMS = (
    Claim("blur_smooth", "the blur mean for all lenses advances in a smooth fashion",
          "worst share of steps nearer than focus where the mean blur drops > 5 % (0-1)",
          "reproduced <= 0.05; different form <= 0.2", _smooth, uses_truth=False),
    Claim("blur_fastest_25mm", "the blur mean for the longer lens advances much faster relative to distance",
          "25 mm blur gained from 1000 to 600 mm over the larger of the other two",
          "reproduced: 25 mm first and >= 2x; different form: first", _fastest, uses_truth=False),
    Claim("spread_at_sharpest", "the variance is significant, especially when the image is sharpest ... decays rapidly",
          "std of the block blur, five frames nearest focus over five nearest the wall (median over runs)",
          "reproduced > 1.5; different form: only the relative spread std/mean > 1.5", _spread_at_sharpest,
          uses_truth=False),
    Claim("hard_to_focus_4.3mm", "the 4.3mm lens in particular does not start at its lowest blur",
          "first frame's blur above the run's lowest, worst 4.3 mm test (fraction)",
          "reproduced >= 0.1 and above the 25 mm's; different form > 0.02", _hard_to_focus, uses_truth=False),
    Claim("looming_noisy", "the calculated looming values are clearly very noisy",
          "mean |raw - MA| looming over mean |true looming| (median over runs)",
          "reproduced >= 0.5; different form >= 0.2", _noisy),
    Claim("25mm_much_better", "the 25mm telephoto shows much better looming results than the two shorter",
          "25 mm MA error over the better of 8 mm and 4.3 mm",
          "reproduced <= 0.5; different form < 1", _long_lens_best),
    Claim("short_underestimated", "the 4.3mm lens was underestimated",
          "signed MA bias over MA error, the worse of 8 mm and 4.3 mm (-1: always under)",
          "reproduced <= -0.5 for both; different form: for one", _short_underestimated),
    Claim("short_error_not_linear", "their error is clearly not linearly related to range",
          "R^2 of a straight line through the MA error against range, the better short lens",
          "reproduced < 0.8 for both; different form: for one", _not_linear),
    Claim("ma_better_than_kalman", "of the two filters tried, the moving average gave the best results",
          "share of lens x test runs where the MA error is below the Kalman error",
          "reproduced >= 0.75; different form >= 0.5", _ma_beats_kalman),
    Claim("noise_near_sharpest", "the worst noise is located near the sharpest image",
          "mean |raw - MA| looming, the third of frames nearest focus over the third nearest the wall",
          "reproduced > 1.5; different form > 1", _noise_near_sharpest),
    Claim("decrease_at_close_range", "a marked decrease [of looming] at close range, the blur too large to compute",
          "25 mm MA looming over its last 100 mm, over its peak",
          "reproduced < 0.8 and the lowest of the lenses; different form < 0.8", _decrease_at_close_range),
    Claim("25mm_ma_error_0.005", "the 25mm moving-average error is around 0.005",
          "25 mm mean |MA error| (1/frame)",
          f"reproduced within a factor 2 of {PAPER_MA_ERROR}; different form: smaller", _about_0005),
    Claim("better_than_area_looming", "area looming in the literature errs by about 0.01",
          "25 mm mean |MA error| (1/frame), against the literature's 0.01",
          f"reproduced < {AREA_LOOMING_ERROR}", _beats_area_looming),
)


def measure_claim(claim: Claim, results: pd.DataFrame, truth: str) -> tuple[float, str, str]:
    """``(value, verdict, reason)`` of one claim on one estimator's per-frame table."""
    if truth not in TRUTHS:
        raise ValueError(f"truth must be one of {sorted(TRUTHS)}, got {truth!r}")
    need = ["lens", "test", "range_mm", "blur_mean", "blur_valid"]
    missing = [c for c in need if c not in results]
    if missing:
        raise ValueError(f"results is missing the columns {missing} (expected paper_results' table)")
    try:
        value, verdict, reason = claim.evaluate(results, truth)
    except KeyError as exc:  # a column the claim needs (e.g. the focus truth) is not there
        return math.nan, "not measured", f"the table has no column {exc}"
    assert verdict in VERDICTS, verdict
    return float(value), verdict, reason


def claim_table(results: pd.DataFrame, claims=CLAIMS) -> pd.DataFrame:
    """Every claim, its number and verdict for each estimator and truth: ``figures/claims.csv``.

    Parameters
    ----------
    results : pandas.DataFrame
        :func:`blurlib.analysis.experiment.paper_results_by_estimator` (an ``estimator``
        column), or one estimator's :func:`blurlib.analysis.experiment.paper_results`
        (taken as ``exact``). Both truths need ``focus_mm`` to have been given.
    claims : sequence of Claim

    Returns
    -------
    pandas.DataFrame
        One row per claim: ``claim``, ``paper_says``, ``measure``, ``rule``, then per estimator
        ``E`` and truth ``T`` the columns ``E/T`` (the number), ``verdict E/T`` and
        ``reason E/T``.
    """
    if not isinstance(results, pd.DataFrame):
        raise TypeError(f"results must be a pandas DataFrame (paper_results_by_estimator), got {type(results).__name__}")
    by = list(results.groupby("estimator", sort=False)) if "estimator" in results else [("exact", results)]
    order = {e: i for i, e in enumerate(ESTIMATOR_LABELS)}
    by.sort(key=lambda kv: order.get(kv[0], len(order)))
    rows = []
    for c in claims:
        row = {"claim": c.key, "paper_says": c.paper_says, "measure": c.measure, "rule": c.rule}
        for estimator, res in by:
            for truth in TRUTHS:
                v, verdict, reason = measure_claim(c, res, truth if c.uses_truth else "object")
                row[f"{estimator}/{truth}"] = v
                row[f"verdict {estimator}/{truth}"] = verdict
                row[f"reason {estimator}/{truth}"] = reason
        rows.append(row)
    return pd.DataFrame(rows)
