"""The README's results table, printed from ``figures/summary.csv`` (markdown).

    python scripts/results_table.py [--summary figures/summary.csv]

Moving-average looming error (mean |estimate - true|, 1/frame), mean over the two tests, per
lens: the paper's form L = Δσ/σ with the paper's estimator (Hu & de Haan as published) and
with blurlib's, each against the object's looming v/R and against the focus-referenced L_f;
and blurlib's corrected form against v/R. Paste its output into the README after
``make figures`` (the numbers then match the committed summary; ``make check-figures`` says
when they move).
"""

from __future__ import annotations

import argparse

import pandas as pd

COLUMNS = [  # (header, estimator, method, truth)
    ("paper's estimator, L = Δσ/σ, vs v/R", "hu2006", "paper", "object"),
    ("paper's estimator, L = Δσ/σ, vs L_f", "hu2006", "paper", "focus"),
    ("blurlib, L = Δσ/σ, vs v/R", "exact", "paper", "object"),
    ("blurlib, L = Δσ/σ, vs L_f", "exact", "paper", "focus"),
    ("blurlib, corrected, vs v/R", "exact", "corrected", "object"),
]


def table(summary: pd.DataFrame) -> str:
    ma = summary[summary["filter"] == "ma"]
    lines = ["| lens | " + " | ".join(h for h, *_ in COLUMNS) + " |", "| --- " * (len(COLUMNS) + 1) + "|"]
    for lens in ("25mm", "8mm", "4.3mm", "50mm"):
        cells = []
        for _, est, method, truth in COLUMNS:
            g = ma[(ma["estimator"] == est) & (ma["method"] == method) & (ma["truth"] == truth) & (ma["lens"] == lens)]
            v = g["mean_abs_error"].mean()
            cells.append("–" if pd.isna(v) else f"{v:.4f}" if v < 0.01 else f"{v:.3f}")
        lines.append(f"| {lens.replace('mm', ' mm')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--summary", default="figures/summary.csv")
    a = p.parse_args(argv)
    print(table(pd.read_csv(a.summary)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
