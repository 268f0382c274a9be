"""``xml.sax.saxutils``'s ``escape`` and ``quoteattr``, imported on first use.

``xml.sax.saxutils`` imports ``urllib.request`` (and with it ``http.client`` and ``ssl``): ~0.1 s of
CPU that every reader module would pay at import, and with them every ``synpipe inspect``, though
only the writers of MMM and MVNX files call these.
"""

from __future__ import annotations


def escape(data: str) -> str:
    from xml.sax.saxutils import escape as _escape

    return _escape(data)


def quoteattr(data: str) -> str:
    from xml.sax.saxutils import quoteattr as _quoteattr

    return _quoteattr(data)
