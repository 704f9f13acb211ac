"""The notebooks: committed clean, one parameters cell, and each one runs and writes its figures.

Execution uses papermill with the ``python3`` kernel (the venv's, ``make env``) and
``cwd = notebooks/``; figures go to a temporary folder, and a notebook that reads the
rendered synthetic data (its parameters cell names ``../data/synthetic``) is given the
session's copy instead (the ``synthetic_data`` fixture, tests/conftest.py). The measured table
is cached by :func:`blurlib.analysis.experiment.paper_results`, so it is measured once for all the
notebooks that read it. Executing them is ``slow`` (``make test-fast`` leaves it out).
"""

import os
from pathlib import Path

import nbformat
import pandas as pd
import pytest


ROOT = Path(__file__).resolve().parent.parent
NB_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("[0-9][0-9]_*.ipynb"))

LOOM = ["lens", "test", "range_mm", "looming_true", "looming_true_focus"]
ERR = ["lens", "test", "range_mm"]
EXPECTED = {
    "01_thin_lens_and_blur_map": {
        "fig01_circle_of_confusion": ["lens", "range_mm", "blur_circle_px"],
        "fig02_blur_map": ["row", "col", "sigma_px", "status", "in_window", "pixel_sigma_px"],
    },
    "02_blur_vs_range": {"fig03_blur_mean": ERR + ["blur_mean", "estimator"]},
    "03_blur_spread_vs_range": {"fig04_blur_std": ERR + ["blur_std", "blur_rel_spread", "estimator"]},
    "04_looming_raw": {"fig05_looming_raw": LOOM + ["looming_raw", "estimator"],
                       "fig08_error_raw": ERR + ["error", "truth", "estimator"]},
    "05_looming_moving_average": {"fig06_looming_ma": LOOM + ["looming_ma", "estimator"],
                                  "fig09_error_ma": ERR + ["error", "truth", "estimator"]},
    "06_looming_kalman": {"fig07_looming_kalman": LOOM + ["looming_kalman", "estimator"],
                          "fig10_error_kalman": ERR + ["error", "truth", "estimator"],
                          "fig15_looming_corrected": LOOM + ["looming_ma", "form"]},
    "07_real_camera": {
        "fig11_real_blur_maps": ["z_mm", "range_mm", "block_row", "block_col", "sigma_px", "status",
                                 "level", "in_window"],
        "fig12_real_blur_vs_range": ["sequence", "z_mm", "range_mm", "blur_mean_px", "blur_median_px",
                                     "blur_std_px", "n_valid_blocks", "defocus_per_mm"],
        "fig13_real_looming": ["form", "sequence", "offset_px", "range_mm", "looming_true",
                               "looming_raw", "looming_ma", "looming_kalman"],
        "fig14_real_range_from_blur": ["sequence", "range_true_mm", "range_est_mm", "rel_error",
                                       "blur_mean_px"],
    },
    "12_longer_lens": {"fig22_longer_lens": LOOM + ["looming_ma", "form"]},
    "08_looming_cues": {"fig16_looming_cues": ["lens", "test", "frame", "range_mm", "looming_true",
                                               "blur_paper", "blur_finite", "scale", "area"]},
    "09_closed_loop_avoidance": {"fig17_closed_loop": ["lens", "ma_window", "cue", "frame", "range_mm",
                                                       "cue_value", "looming_raw", "looming_ma",
                                                       "looming_true", "warning"]},
    "11_your_own_camera": {"fig21_own_camera": ["panel", "range_mm", "looming_true", "looming_raw",
                                                   "looming", "warning", "sequence", "blur_mean"]},
    "10_interactive_defocus_and_looming": {"fig20_defocus_explorer": [
        "focal_length_mm", "f_number", "focus_mm", "range_mm", "current", "blur_circle_px", "sigma_px",
        "looming_true", "looming_paper", "looming_finite", "blur_measured_px"]},
    "13_lines_and_texture": {"fig30_lines_blur_maps": ["row", "col", "sigma_before", "sigma_after",
                                                       "status_before", "status_after", "model"],
                             "fig31_lines_coverage": ["input", "lines", "sigma", "model", "finite",
                                                      "err", "n"],
                             "fig32_texture_blur_maps": ["row", "col", "sigma_before", "sigma_after", "model"],
                             "fig33_texture_approach": ["lens", "setting", "range_mm", "blur_mean",
                                                        "sigma_total_px", "looming_ma", "looming_true"]},
}


def _check_explorer(out_dir):
    """Notebook 10's default state: the current row's blur circle is the thin lens's, and measured."""
    from blurlib.simulate import optics

    data = pd.read_csv(out_dir / "fig20_defocus_explorer.csv")
    now = data[data["current"]].iloc[0]
    cam = optics.Camera(optics.Lens(now["focal_length_mm"], now["f_number"]), focus_mm=now["focus_mm"],
                        pixel_pitch_mm=optics.SENSOR_PITCH_MM)
    assert abs(now["blur_circle_px"] - optics.blur_circle_px(cam, now["range_mm"])) < 1e-4
    assert now["blur_measured_px"] > 0 and now["n_valid_blocks"] > 0
    assert (data.loc[~data["current"], "looming_finite"] - data.loc[~data["current"], "looming_true"]).abs().max() < 1e-6


def _check_claims(out_dir):
    """Notebook 00: claims.csv has every claim, a number and a verdict for each estimator and truth."""
    from blurlib.analysis import claims

    table = pd.read_csv(out_dir / "claims.csv")
    assert list(table["claim"]) == [c.key for c in claims.CLAIMS]
    for e in ("hu2006", "exact"):
        for truth in ("object", "focus"):
            assert table[f"verdict {e}/{truth}"].isin(claims.VERDICTS).all()
            measured = table[f"verdict {e}/{truth}"] != "not measured"
            assert measured.all(), table.loc[~measured, ["claim", f"reason {e}/{truth}"]]
            assert table.loc[measured, f"{e}/{truth}"].notna().all()


#: Checks of a notebook's CSVs beyond their columns, given its output folder.
CSV_CHECKS = {"10_interactive_defocus_and_looming": _check_explorer, "00_the_paper_claim_by_claim": _check_claims}


def test_every_expected_notebook_exists():
    missing = set(EXPECTED) - {p.stem for p in NOTEBOOKS}
    assert not missing, f"notebooks missing: {sorted(missing)}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_clean_with_one_parameters_cell(path):
    import json

    # every cell has its own id, on disk (nbformat >= 5.1; a cell without one warns now and
    # will be an error, and nbformat.read would quietly make one up)
    ids = [c.get("id") for c in json.loads(path.read_text())["cells"]]
    assert None not in ids and len(set(ids)) == len(ids), f"{path.name}: cell ids {ids}"
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{path.name} has no code cells"
    for c in code:
        assert c.outputs == [], f"{path.name}: a code cell has outputs"
        assert c.execution_count is None, f"{path.name}: a code cell has an execution count"
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, f"{path.name}: {len(tagged)} cells tagged 'parameters'"
    assert tagged[0].cell_type == "code"
    # plain literals only: every statement is `name = <literal>`
    import ast

    for stmt in ast.parse(tagged[0].source).body:
        assert isinstance(stmt, ast.Assign), f"{path.name}: parameters cell holds {ast.dump(stmt)[:60]}"
        ast.literal_eval(stmt.value)


#: the data folder a notebook's parameters cell names when it reads ``make data``'s sequences
SYNTHETIC_DEFAULT = "../data/synthetic"


def _default_parameters(path) -> dict:
    """The values a notebook's parameters cell sets (plain literals, as checked above)."""
    import ast

    cell = next(c for c in nbformat.read(path, as_version=4).cells
                if "parameters" in c.metadata.get("tags", []))
    return {t.id: ast.literal_eval(stmt.value) for stmt in ast.parse(cell.source).body for t in stmt.targets}


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_and_writes_its_figures(path, tmp_path, request, monkeypatch):
    import papermill

    monkeypatch.setenv("MPLBACKEND", "Agg")
    out_dir = tmp_path / "figures"
    parameters = {"output_dir": str(out_dir)}
    if _default_parameters(path).get("data_root") == SYNTHETIC_DEFAULT:  # rendered only if needed
        parameters["data_root"] = str(request.getfixturevalue("synthetic_data"))
    papermill.execute_notebook(str(path), str(tmp_path / path.name), kernel_name="python3",
                               cwd=str(NB_DIR), parameters=parameters, progress_bar=False)
    for name, columns in EXPECTED.get(path.stem, {}).items():  # others: must just run
        png, csv = out_dir / f"{name}.png", out_dir / f"{name}.csv"
        assert png.exists() and png.stat().st_size > 1000, f"{png.name} missing or empty"
        data = pd.read_csv(csv)
        assert len(data) > 0, f"{csv.name} has no rows"
        missing = set(columns) - set(data.columns)
        assert not missing, f"{csv.name} lacks columns {sorted(missing)}"
    if path.stem in CSV_CHECKS:
        CSV_CHECKS[path.stem](out_dir)
