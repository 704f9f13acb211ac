"""The package's version, in one place: pyproject.toml, the face and `blurlib --version` read it."""

__version__ = "0.1.0"
