"""scripts/check_figures.py: the figure check CI runs, on constructed folders (no make figures).

A number moved in its last printed digit passes; a move a reader could see, a NaN that appears,
a changed text cell, a new or missing file fail, and the report names the file and column.
"""

import importlib.util
import io
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("check_figures", ROOT / "scripts" / "check_figures.py")
cf = importlib.util.module_from_spec(_spec)
sys.modules["check_figures"] = cf  # its dataclasses look their module up there
_spec.loader.exec_module(cf)

TABLE = pd.DataFrame({"lens": ["25mm", "25mm", "8mm", "8mm"], "warning": [None, "True", None, "False"], "range_mm": [800.0, 780.0, 800.0, 780.0],
                      "blur_mean": [1.98808, 2.05338, 0.872068, np.nan], "error": [0.0123, -0.0004, 0.0, 1e-9]})


def _png(path: Path, img: np.ndarray) -> None:
    Image.fromarray(img).save(path)


def _folders(tmp_path: Path):
    ref, new = tmp_path / "ref", tmp_path / "new"
    ref.mkdir()
    TABLE.to_csv(ref / "fig.csv", index=False, float_format="%.6g")
    img = np.zeros((40, 60, 3), np.uint8)
    img[10:30, 10:50] = 200
    _png(ref / "fig.png", img)
    shutil.copytree(ref, new)
    return ref, new, img


def _run(ref: Path, new: Path, **kw):
    return {r.path: r for r in cf.check(new, cf.FolderReference(ref), **kw)}


def test_identical_folders_pass(tmp_path):
    ref, new, _ = _folders(tmp_path)
    reps = _run(ref, new)
    assert all(r.ok and r.identical for r in reps.values()) and set(reps) == {"fig.csv", "fig.png"}


def test_last_digit_moves_pass_and_are_reported(tmp_path):
    ref, new, img = _folders(tmp_path)
    moved = TABLE.copy()
    moved.loc[0, "blur_mean"] = 1.98807  # the other machine's value (issue 30)
    moved.loc[1, "error"] = -0.000400001  # near zero: judged against the column's size
    moved.to_csv(new / "fig.csv", index=False, float_format="%.6g")
    img2 = img.copy()
    img2[10, 10] = 199  # one antialiased pixel
    _png(new / "fig.png", img2)
    reps = _run(ref, new)
    assert reps["fig.csv"].ok and not reps["fig.csv"].identical
    assert "within tolerance" in reps["fig.csv"].lines[0]
    assert reps["fig.png"].ok
    assert not _run(ref, new, exact=True)["fig.csv"].ok  # the same machine demands the bytes


@pytest.mark.parametrize("col, row, value, words", [
    ("blur_mean", 0, 2.0, "blur_mean: 1 of 3 values moved"),
    ("blur_mean", 3, 0.5, "became or stopped being NaN"),
    ("blur_mean", 2, np.nan, "became or stopped being NaN"),
    ("error", 0, 0.0124, "error: 1 of 4 values moved"),
    ("lens", 2, "4.3mm", "lens: 1 text cells differ"),
    ("warning", 0, "True", "warning: 1 text cells differ"),
])
def test_a_visible_change_fails_and_names_the_column(tmp_path, col, row, value, words):
    ref, new, _ = _folders(tmp_path)
    moved = TABLE.copy()
    moved.loc[row, col] = value
    moved.to_csv(new / "fig.csv", index=False, float_format="%.6g")
    reps = _run(ref, new)
    assert not reps["fig.csv"].ok
    assert any(words in line for line in reps["fig.csv"].lines), reps["fig.csv"].lines
    assert reps["fig.png"].ok  # the image itself did not change


def test_shape_and_columns_must_match():
    assert "row count" in cf.compare_tables(TABLE, TABLE.iloc[:3])[0]
    assert "columns differ" in cf.compare_tables(TABLE, TABLE.rename(columns={"error": "err"}))[0]
    assert cf.compare_tables(TABLE, TABLE.copy()) == []


def test_an_image_that_changed_while_its_data_did_not_fails(tmp_path):
    ref, new, img = _folders(tmp_path)
    img2 = img.copy()
    img2[0, 0] = 255
    _png(new / "fig.png", img2)
    rep = _run(ref, new)["fig.png"]
    assert not rep.ok and "data beside it are identical" in rep.lines[0]


def test_an_image_that_changed_much_fails_even_when_its_data_moved_within_tolerance(tmp_path):
    ref, new, img = _folders(tmp_path)
    moved = TABLE.copy()
    moved.loc[0, "blur_mean"] = 1.98807
    moved.to_csv(new / "fig.csv", index=False, float_format="%.6g")
    img2 = img.copy()
    img2[:, :10] = 90  # a sixth of the image: a changed curve, not last bits
    _png(new / "fig.png", img2)
    rep = _run(ref, new)["fig.png"]
    assert not rep.ok and "pixels differ" in rep.lines[0]
    _png(new / "fig.png", img[:20])
    assert "size differs" in _run(ref, new)["fig.png"].lines[0]


def test_new_and_missing_files_fail(tmp_path):
    ref, new, _ = _folders(tmp_path)
    (new / "fig.png").unlink()
    (new / "extra.csv").write_text("a\n1\n")
    reps = _run(ref, new)
    assert not reps["fig.png"].ok and "missing" in reps["fig.png"].lines[0]
    assert not reps["extra.csv"].ok and "new" in reps["extra.csv"].lines[0]


def test_the_command_exits_1_with_a_report_and_2_for_a_bad_argument(tmp_path, capsys):
    ref, new, _ = _folders(tmp_path)
    assert cf.main(["--figures", str(new), "--reference", str(ref)]) == 0
    moved = TABLE.copy()
    moved.loc[0, "range_mm"] = 900.0
    moved.to_csv(new / "fig.csv", index=False, float_format="%.6g")
    assert cf.main(["--figures", str(new), "--reference", str(ref)]) == 1
    out = capsys.readouterr().out
    assert "FAIL fig.csv" in out and "range_mm" in out and "1 failing" in out
    with pytest.raises(SystemExit) as exc:
        cf.main(["--figures", str(tmp_path / "nowhere"), "--reference", str(ref)])
    assert exc.value.code == 2 and "--figures" in capsys.readouterr().err


def test_the_committed_figures_are_read_from_git():
    ref = cf.GitReference("HEAD")
    names = ref.names()
    assert "summary.csv" in names
    table = pd.read_csv(io.BytesIO(ref.read("summary.csv")))
    assert {"method", "lens", "mean_abs_error"} <= set(table.columns)


def test_a_spike_in_a_column_does_not_hide_a_change_of_its_small_values():
    # the spread of fig. 4: 0.02 px at most ranges, one spike of 2 px; a 10 % change of the
    # small values must fail although it is far below the tolerance times the spike
    ref = pd.DataFrame({"blur_std": [0.02, 0.021, 2.0, 0.019, 0.02]})
    new = ref.copy()
    new.loc[0, "blur_std"] = 0.022
    assert any("blur_std" in p for p in cf.compare_tables(ref, new))
    new.loc[0, "blur_std"] = 0.02 * (1 + 2e-4)  # a last-bit move of the same value passes
    assert cf.compare_tables(ref, new) == []


def test_integer_columns_must_be_equal():
    ref = pd.DataFrame({"range_mm": [1000, 980, 960], "n_valid_blocks": [17, 16, 14]})
    new = ref.copy()
    new.loc[1, "range_mm"] = 981  # within the float tolerance of 980, but a range is an integer
    assert any("range_mm" in p for p in cf.compare_tables(ref, new))
    assert cf.compare_tables(ref, ref.copy()) == []


def test_a_revision_git_does_not_know_is_a_bad_argument(capsys):
    with pytest.raises(SystemExit) as exc:
        cf.GitReference("no-such-revision-anywhere")
    assert exc.value.code == 2 and "git" in capsys.readouterr().err
