"""Import every built-in reader so that it registers itself."""

from synpipe.io import glove, mmm  # noqa: F401
