"""The reproduction's command line and summary table: looming error per lens, test, filter, method.

The last stage of the data flow (``experiment -> calibrate -> report``): it renders the
approach sequences (:func:`blurlib.experiment.make_data`), reads the per-frame tables of
:func:`blurlib.experiment.paper_results`, applies the corrections of :mod:`blurlib.calibrate`
and writes ``figures/summary.csv``. ``make data`` and ``make figures`` run it::

    python -m blurlib.report make-data --out data/synthetic
    python -m blurlib.report summary --data data/synthetic --figures figures

Like :mod:`blurlib.plotting`, it is a consumer: ``import blurlib`` does not import it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from .calibrate import calibrate_focus_offset, corrected_results
from .experiment import PAPER, ApproachConfig, make_data, paper_results, summarise


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """Looming errors of every method, one row per method x lens x test x filter.

    Parameters
    ----------
    results : pandas.DataFrame
        Per-frame table of :func:`blurlib.experiment.paper_results`.

    Returns
    -------
    pandas.DataFrame
        :func:`blurlib.experiment.summarise` rows for ``method="paper"`` (the paper's
        ``L = dc / c``) and ``method="finite_focus"`` (``L = dc / (c + c_f)`` with ``c_f``
        from a per-run straight-line fit of blur against 1 / range).
    """
    corrected = corrected_results(results, calibrate_focus_offset(results))
    return pd.concat([summarise(results, "paper"), summarise(corrected, "finite_focus")],
                     ignore_index=True)


def write_summary(data_root="data/synthetic", figures="figures",
                  config: ApproachConfig = PAPER) -> pd.DataFrame:
    """Compute :func:`summary_table` on the rendered approaches and write ``summary.csv``.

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
    summ = summary_table(paper_results(config, data_root))
    out = Path(figures)
    out.mkdir(parents=True, exist_ok=True)
    summ.to_csv(out / "summary.csv", index=False, float_format="%.6g")
    return summ


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m blurlib.report",
                                description="render the approach data; write figures/summary.csv")
    sub = p.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("make-data", help="render the synthetic approach sequences")
    d.add_argument("--out", default="data/synthetic", help="output folder")
    d.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    s = sub.add_parser("summary", help="write summary.csv (looming errors per method)")
    s.add_argument("--data", default="data/synthetic", help="rendered sequences (make data)")
    s.add_argument("--figures", default="figures", help="output folder")
    a = p.parse_args(argv)
    if a.cmd == "make-data":
        make_data(a.out, PAPER, workers=a.workers)
    else:
        print(write_summary(a.data, a.figures).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
