"""``python -m blurlib.estimate build-tables``: rebuild the PSF tables shipped in ``tables/``;
``python -m blurlib.estimate warm``: compile the fast path's kernels once (``make env`` does).

See :mod:`blurlib.estimate.psf_tables`, docs/psf-models.md and :mod:`blurlib.estimate._kernels`.
"""

import sys

if __name__ == "__main__":
    if sys.argv[1:] == ["warm"]:
        import time

        from ._kernels import warm

        t = time.perf_counter()
        warm()
        print(f"blurlib.estimate kernels compiled and cached ({time.perf_counter() - t:.1f} s)")
        sys.exit(0)
    from .psf_tables import main

    sys.exit(main())
