"""scripts/fetch_fpd_xp005.sh against a fake upstream repository (a local git repo, no internet).

It must complete a folder that already holds the repository's sample (byte-identical files
kept, missing ones added) and refuse, changing nothing, when a file there differs.
"""

import os
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "fetch_fpd_xp005.sh"
ZS = (2, 1, 0, -1)


def _git(*args, cwd):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                   env={**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t",
                        "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"})


@pytest.fixture
def upstream(tmp_path):
    """A fake fpd-vision: XP005-focal-range/img/rep{1,2}/img{1,2,3}/ with tiny JPEGs."""
    repo = tmp_path / "fpd-vision"
    folder = repo / "XP005-focal-range"
    for rep in (1, 2):
        for n in (1, 2, 3):
            d = folder / "img" / f"rep{rep}" / f"img{n}"
            d.mkdir(parents=True)
            for z in ZS:
                img = np.full((8, 8, 3), 40 + 10 * n + z, np.uint8)
                assert cv2.imwrite(str(d / f"XP005_Z{z}X0Y0@{rep}#{n}.jpg"), img)
    (folder / "README.md").write_text("### Experiment XP005\n")
    (repo / "LICENSE").write_text("The MIT License (MIT)\n")
    (repo / "other").mkdir()
    (repo / "other" / "big.bin").write_bytes(b"x" * 1000)  # outside the sparse folder
    _git("init", "-q", cwd=repo)
    _git("config", "uploadpack.allowFilter", "true", cwd=repo)
    _git("add", "-A", cwd=repo)
    _git("commit", "-qm", "fake", cwd=repo)
    return repo


def _fetch(upstream, dest):
    env = {**os.environ, "FPD_VISION_URL": upstream.as_uri()}
    return subprocess.run(["bash", str(SCRIPT), str(dest)], env=env, capture_output=True, text=True)


def _jpgs(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*.jpg"))


def test_fetch_into_an_empty_folder(upstream, tmp_path):
    dest = tmp_path / "data" / "fpd-xp005"
    res = _fetch(upstream, dest)
    assert res.returncode == 0, res.stderr
    assert len(_jpgs(dest)) == 2 * 3 * len(ZS)
    assert (dest / "LICENSE").read_text().startswith("The MIT License")
    assert (dest / "SOURCE-README.md").is_file() and (dest / "FETCHED.txt").is_file()
    assert not (dest / "other").exists() and not list(dest.rglob("*.part"))


def test_fetch_completes_a_sample_and_keeps_its_files(upstream, tmp_path):
    dest = tmp_path / "fpd-xp005"
    src = upstream / "XP005-focal-range"
    sample = [f"img/rep1/img1/XP005_Z{z}X0Y0@1#1.jpg" for z in (2, 0)]
    for name in sample:
        (dest / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src / name, dest / name)
    before = {n: (dest / n).stat().st_mtime_ns for n in sample}
    res = _fetch(upstream, dest)
    assert res.returncode == 0, res.stderr
    assert len(_jpgs(dest)) == 2 * 3 * len(ZS)
    assert {n: (dest / n).stat().st_mtime_ns for n in sample} == before  # kept, not rewritten
    for name in _jpgs(dest):
        assert (dest / name).read_bytes() == (src / name).read_bytes()


def test_fetch_refuses_a_differing_file_and_changes_nothing(upstream, tmp_path):
    dest = tmp_path / "fpd-xp005"
    bad = dest / "img" / "rep1" / "img1" / "XP005_Z1X0Y0@1#1.jpg"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"not the upstream bytes")
    res = _fetch(upstream, dest)
    assert res.returncode != 0
    assert "differs from upstream" in res.stderr and "Traceback" not in res.stderr
    assert _jpgs(dest) == ["img/rep1/img1/XP005_Z1X0Y0@1#1.jpg"]
    assert bad.read_bytes() == b"not the upstream bytes"
