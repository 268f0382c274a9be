"""The embedded demo corpus (see :mod:`synpipe.demo.corpus`)."""
