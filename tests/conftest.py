"""Shared test set-up: the rendered synthetic data, the ``slow`` marker, and closing figures.

**The fast subset.** ``make test`` (``pytest -q``) runs every test. While working, rerun
``make test-fast`` (``pytest -q -m "not slow"``): it leaves out the tests marked ``slow``,
those that execute the notebooks, render the paper's approach sequences (``make_data``, or any
test that uses the :func:`synthetic_data` fixture below: marked here, so a new one cannot
forget), start a Dask client, rebuild inversion tables, or otherwise take more than about 5 s.
Run ``make test`` before a commit: the slow tests are the ones that check the pieces together.

**The rendered data.** :func:`synthetic_data` is the paper's data set (``experiment.PAPER``,
what ``make data`` renders and the figures are made from), rendered once into a folder outside
the checkout, beside pytest's own temporary folders (``.../pytest-of-<user>/blurlib-synthetic/``),
and reused by later sessions for as long as the configuration and the package's files are
the same (the folder is named by their hash, so a change renders it anew, which takes minutes).
Tests never write into ``data/synthetic``. ``make test`` runs the tests in parallel
(pytest-xdist, one process per core): the processes share that one folder, and a lock beside
it lets one of them render while the others wait for it (rendering it twice at once would
take twice the cores for the same bytes).

Figures: plotting functions return them to the caller, who closes them; a test that only
checks the data would otherwise pile them up and matplotlib warns at 20, so every test's
open figures are closed after it.
"""

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import pytest

#: how many rendered data sets (of different package versions) are kept; the oldest go
KEEP_DATA_SETS = 3


def _data_key(config) -> str:
    """The configuration's key and the bytes of every file of the package (it renders the
    frames and chooses each hand focus with the estimator): a change to either is new data."""
    import blurlib

    h = hashlib.sha1(config.key().encode())
    package = Path(blurlib.__file__).resolve().parent
    for p in sorted(package.rglob("*")):
        if p.is_file() and "__pycache__" not in p.parts:
            h.update(p.relative_to(package).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _prune(base: Path, keep: Path) -> None:
    """Remove all but the KEEP_DATA_SETS most recently used data sets, and renders a killed
    session left half-done (hidden, a day old)."""
    done = sorted((p for p in base.iterdir() if p.is_dir() and not p.name.startswith(".")),
                  key=lambda p: p.stat().st_mtime, reverse=True)
    for p in done[KEEP_DATA_SETS:]:
        if p != keep:
            shutil.rmtree(p, ignore_errors=True)
    for p in base.glob(".*"):
        if p.is_dir() and time.time() - p.stat().st_mtime > 86400:
            shutil.rmtree(p, ignore_errors=True)


@contextlib.contextmanager
def _locked(path: Path):
    """Hold an exclusive lock on the file ``path`` (made if missing): one process at a time,
    across the parallel test processes and other sessions; the lock goes with the process."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock; two renders at once still give one data set
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _temp_root(tmp_path_factory) -> Path:
    """``.../pytest-of-<user>/``, the folder of every session's temporary folders: a parallel
    run's process has its own one more level down (``pytest-N/popen-gw0``)."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    return base.parent


@pytest.fixture(scope="session")
def synthetic_data(tmp_path_factory) -> Path:
    """The folder of the paper's rendered approach sequences (``experiment.PAPER``), outside
    the checkout: rendered here if this package version has none yet, else reused."""
    from blurlib.analysis import experiment

    config = experiment.PAPER
    base = _temp_root(tmp_path_factory) / "blurlib-synthetic"
    base.mkdir(parents=True, exist_ok=True)
    with _locked(base / ".lock"):  # the other processes wait, then find it rendered
        return _synthetic_data(base, config)


def _synthetic_data(base: Path, config) -> Path:
    from blurlib.analysis import experiment
    from blurlib.io.atomic import MARKER

    root = base / _data_key(config)
    if not (root / MARKER).exists():
        # rendered into a private folder, then renamed into place whole: a killed session leaves
        # no half data set under the final name, and of two sessions rendering at once the
        # second finds the first's folder and keeps it
        work = Path(tempfile.mkdtemp(prefix=f".{root.name}-", dir=base))
        experiment.make_data(work, config, verbose=False)
        try:
            os.rename(work, root)
        except OSError:
            if not (root / MARKER).exists():  # not another session's: a pruning cut short
                raise RuntimeError(f"{root} is not a complete data set: delete it") from None
            shutil.rmtree(work, ignore_errors=True)
    assert json.loads((root / MARKER).read_text())["config"] == config.key(), root
    os.utime(root)  # in use: the pruning keeps the most recently used
    _prune(base, root)
    return root


def _reads_paper_results(item) -> bool:
    """A notebook test whose notebook reads the measured table (``paper_results``, cached in
    build/cache by the first notebook that measures it)."""
    if getattr(item, "originalname", None) != "test_notebook_runs_and_writes_its_figures":
        return False  # (a doctest has no name of its own)
    return "paper_results" in Path(item.callspec.params["path"]).read_text()


def pytest_collection_modifyitems(items):
    """A test that uses the rendered data may render it (minutes): it is slow.

    In a parallel run (``make test``, ``--dist loadgroup``) the notebooks that read the measured
    table run one after another in one process: the first measures it (slow, on every
    core) and caches it, the others read the cache, where two at once would each measure it."""
    for item in items:
        if "synthetic_data" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)
        if _reads_paper_results(item):
            item.add_marker(pytest.mark.xdist_group("paper_results"))


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:  # only if the test drew something
        sys.modules["matplotlib.pyplot"].close("all")
