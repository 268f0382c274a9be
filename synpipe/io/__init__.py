"""Readers and writers of recording formats (know formats, nothing about models).

The reader registry and the ``read_any`` front door are in :mod:`synpipe.io.registry`.
This package's ``__init__`` imports nothing, so that a stage importing only the
processed-recording store does not depend on (and is not invalidated by) the readers.
"""
