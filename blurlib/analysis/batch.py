"""Many recordings: one task per sequence, on one machine or a Dask cluster.

Sequences are independent, so a collection of recordings parallelises by sequence.
:func:`blur_sequences` runs :func:`blurlib.analysis.experiment.sequence_blur` on each: serially in
this process without a client, or as one task per sequence submitted to a
``dask.distributed.Client`` the caller made (a laptop's ``LocalCluster``, an HPC or cloud
cluster). blurlib has no scheduler of its own: Dask places, retries and reports the tasks.
See docs/realtime.md ("Many recordings").

Frames are read where the task runs: a folder's frames (paths) and a video
(:func:`blurlib.io.datasets.load_video`, reopened on the worker) must be reachable from the
workers under the same path; in-memory frames travel with the task.

References
----------
.. [1] M. Rocklin, "Dask: parallel computation with blocked algorithms and task scheduling",
       Proc. 14th Python in Science Conference, 2015, doi:10.25080/Majora-7b98e3ed-013.
"""

from __future__ import annotations

from collections.abc import Mapping

from .._checks import _abbrev
from ..io.datasets import ImageSequence
from .experiment import sequence_blur

__all__ = ["blur_sequences"]


def blur_sequences(sequences, client=None, **kwargs):
    """Per-frame blur tables of many sequences, one task per sequence.

    Parameters
    ----------
    sequences : sequence or mapping of blurlib.io.datasets.ImageSequence
        The recordings (a list, or a dict name -> sequence).
    client : dask.distributed.Client, optional
        Submit one task per sequence to this client (``client.submit``, then
        ``client.gather``). Default None: run them one after another here.
    **kwargs
        Passed to :func:`blurlib.analysis.experiment.sequence_blur` (``window``, ``settings``,
        ``workers``, ...). ``progress`` defaults to False with a client. With a client,
        ``workers`` must be 1: the cluster is the parallelism (a Dask worker process cannot
        start a process pool of its own).

    Returns
    -------
    list or dict of pandas.DataFrame
        One table per sequence, in the order (or with the keys) of ``sequences``, equal to
        ``sequence_blur(seq, **kwargs)`` run serially.

    Raises
    ------
    TypeError
        ``sequences`` is not a list/tuple/dict of ImageSequence (the message names the first
        wrong entry), or ``client`` has no ``submit``/``gather``.
    ValueError
        ``workers`` other than 1 with a client. Errors of a task are re-raised here by Dask.

    Examples
    --------
    With a cluster of four single-threaded worker processes on this machine::

        from dask.distributed import Client
        client = Client(n_workers=4, threads_per_worker=1)
        tables = blur_sequences([load_video(p) for p in videos], client)
    """
    if isinstance(sequences, Mapping):
        keys, seqs = list(sequences), list(sequences.values())
    elif isinstance(sequences, (list, tuple)):
        keys, seqs = None, list(sequences)
    else:
        raise TypeError(
            f"sequences must be a list, tuple or dict of blurlib.io.datasets.ImageSequence, "
            f"got {_abbrev(sequences)} ({type(sequences).__name__})"
        )
    for i, s in enumerate(seqs):
        if not isinstance(s, ImageSequence):
            where = repr(keys[i]) if keys is not None else i
            raise TypeError(
                f"sequences[{where}] must be a blurlib.io.datasets.ImageSequence, "
                f"got {_abbrev(s)} ({type(s).__name__})"
            )
    if client is None:
        tables = [sequence_blur(s, **kwargs) for s in seqs]
    else:
        if not (callable(getattr(client, "submit", None)) and callable(getattr(client, "gather", None))):
            raise TypeError(
                f"client must be a dask.distributed.Client (with submit and gather) or None, "
                f"got {_abbrev(client)} ({type(client).__name__})"
            )
        if kwargs.get("workers", 1) != 1:
            raise ValueError(
                f"workers must be 1 with a client (Dask runs one task per sequence), "
                f"got {kwargs['workers']!r}"
            )
        kwargs.setdefault("progress", False)
        futures = [client.submit(sequence_blur, s, pure=False, **kwargs) for s in seqs]
        tables = client.gather(futures)
    return dict(zip(keys, tables)) if keys is not None else list(tables)
