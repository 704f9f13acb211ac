"""Many recordings on Dask: one task per sequence, results equal to serial."""

import pickle

import numpy as np
import pandas as pd
import pytest
from distributed import Client

from blurlib.analysis import batch, experiment
from blurlib.io.datasets import ImageSequence, load_synthetic

pytestmark = pytest.mark.slow  # a Dask client, on the rendered data


@pytest.fixture(scope="module")
def sequences(synthetic_data):
    """Four frames of each of three make-data approaches (frames read from disk where they run)."""
    out = {}
    for lens, test in (("25mm", 1), ("8mm", 2), ("4.3mm", 1)):
        s = load_synthetic(synthetic_data, lens, test)
        out[s.name] = ImageSequence(paths=s.paths[::10], range_mm=s.range_mm[::10], name=s.name)
    return out


@pytest.fixture(scope="module")
def client():
    with Client(processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None) as c:
        yield c


def test_dask_equals_serial(sequences, client):
    serial = {k: experiment.sequence_blur(s, progress=False) for k, s in sequences.items()}
    on_dask = batch.blur_sequences(sequences, client)
    assert list(on_dask) == list(sequences)
    for k in sequences:
        pd.testing.assert_frame_equal(on_dask[k], serial[k])
    as_list = batch.blur_sequences(list(sequences.values()), client, window=0.4)
    want = experiment.sequence_blur(list(sequences.values())[1], window=0.4, progress=False)
    pd.testing.assert_frame_equal(as_list[1], want)
    assert not as_list[1]["blur_mean"].equals(serial[list(sequences)[1]]["blur_mean"])  # window passed


def test_no_client_runs_here(sequences):
    seqs = list(sequences.values())[:1]
    got = batch.blur_sequences(seqs, progress=False)
    pd.testing.assert_frame_equal(got[0], experiment.sequence_blur(seqs[0], progress=False))


def test_a_sequence_pickles_for_a_process_worker(sequences):
    s = next(iter(sequences.values()))
    t = pickle.loads(pickle.dumps(s))
    np.testing.assert_array_equal(t.frames[1], s.frames[1])
    np.testing.assert_array_equal(t.range_mm, s.range_mm)


def test_errors_surface_and_inputs_are_checked(client, sequences):
    with pytest.raises(TypeError, match=r"sequences\[1\]"):
        batch.blur_sequences([next(iter(sequences.values())), "frames/"], client)
    with pytest.raises(TypeError, match="sequences must be"):
        batch.blur_sequences(next(iter(sequences.values())), client)
    with pytest.raises(TypeError, match="client"):
        batch.blur_sequences(list(sequences.values()), client="tcp://localhost:8786")
    with pytest.raises(ValueError, match="workers"):
        batch.blur_sequences(list(sequences.values()), client, workers=2)
    bad = ImageSequence(frames=[np.zeros((8, 8), np.uint8)])  # smaller than a block
    with pytest.raises(ValueError, match="block"):  # a task's error is re-raised by Dask
        batch.blur_sequences([bad], client)
