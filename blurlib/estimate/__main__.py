"""``python -m blurlib.estimate build-tables``: rebuild the PSF tables shipped in ``tables/``.

See :mod:`blurlib.estimate.psf_tables` and docs/psf-models.md.
"""

import sys

from .psf_tables import main

if __name__ == "__main__":
    sys.exit(main())
