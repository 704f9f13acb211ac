"""Shared test set-up: close the figures a test leaves open (plotting functions return them
to the caller, who closes them; a test that only checks the data would otherwise pile them up
and matplotlib warns at 20)."""

import pytest


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import sys

    if "matplotlib.pyplot" in sys.modules:  # only if the test drew something
        sys.modules["matplotlib.pyplot"].close("all")
