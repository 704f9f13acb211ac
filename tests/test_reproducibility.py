"""Same seed, same figures: a figure notebook run twice from the data gives identical CSVs.

This is `make figures` on a reduced scale: notebook 05 (moving-average looming, figs 6 and 9)
executed twice by papermill with the results cache off, so both runs measure every frame
again from the PNGs, and the plotted data must match byte for byte.
"""

import papermill
import pytest

from blurlib.analysis import experiment

NOTEBOOKS = experiment.REPO_ROOT / "notebooks"


@pytest.mark.slow  # a notebook executed twice, measuring every frame each time
def test_figure_csvs_identical_across_runs(tmp_path, synthetic_data):
    outs = []
    for k in (1, 2):
        out = tmp_path / f"run{k}"
        papermill.execute_notebook(
            str(NOTEBOOKS / "05_looming_moving_average.ipynb"), str(tmp_path / f"nb{k}.ipynb"),
            kernel_name="python3", cwd=str(NOTEBOOKS), progress_bar=False,
            parameters={"output_dir": str(out), "data_root": str(synthetic_data), "use_cache": False},
        )
        outs.append(out)
    csvs = sorted(p.name for p in outs[0].glob("*.csv"))
    assert csvs == ["fig06_looming_ma.csv", "fig09_error_ma.csv"]
    for name in csvs:
        a, b = (outs[0] / name).read_bytes(), (outs[1] / name).read_bytes()
        assert len(a) > 1000
        assert a == b, name
