"""Documentation beside the data: READMEs, licences, notes, a ROS ``package.xml``.

Real dataset folders carry them (``README.md``, ``LICENSE``, ``License.txt``, ``COPYING``,
``*.rst``, the ``package.xml`` of a ROS package).  They are registered as an auxiliary kind
``documentation`` so that ingest lists them as "not data: documentation" instead of as files
no reader recognises.  Claimed by name (and for ``package.xml`` by its root element
``<package>``), never when a reader claims the content: a recording stays a recording
whatever it is called.
"""

from __future__ import annotations

import re
from pathlib import Path

from synpipe.io.registry import AuxSpec, register_aux, sniff_format, xml_root

#: Words that make a file name (or its folder's name) documentation.
DOC_WORDS = frozenset({"readme", "license", "licence", "licenses", "licences", "copying",
                       "changelog", "changes", "notice", "authors", "contributing", "history"})
#: Suffixes that are documentation whatever the name.
DOC_SUFFIXES = frozenset({".md", ".markdown", ".rst"})
#: Suffixes a documentation-named file may have (none, text, or one like ``COPYING.LESSER``);
#: a data suffix (``readme_glove.csv``) is not documentation.
_DATA_SUFFIXES = frozenset({".csv", ".tsv", ".xml", ".mvnx", ".mat", ".bag", ".db3", ".mcap",
                            ".yaml", ".yml", ".json", ".h5", ".cal", ".xmlskel"})


def _words(name: str) -> set[str]:
    return set(re.split(r"[^a-z0-9]+", name.lower()))


def sniff_documentation(head: bytes, path: Path) -> bool:
    """True for a README, licence, changelog or notes file, or a ROS ``package.xml``."""
    path = Path(path)
    if path.name == "package.xml":
        return xml_root(head, path) == "package"
    suffix = path.suffix.lower()
    named = suffix in DOC_SUFFIXES or (
        suffix not in _DATA_SUFFIXES
        and bool((_words(path.name) | _words(path.parent.name)) & DOC_WORDS))
    return named and sniff_format(path) is None


def describe_documentation(path: Path) -> str:
    path = Path(path)
    size = path.stat().st_size
    if path.name == "package.xml":
        import xml.etree.ElementTree as ET

        try:
            name = (ET.parse(path).getroot().findtext("name") or "").strip()
        except ET.ParseError:
            name = ""
        return (f"ROS package manifest{f' of {name}' if name else ''} ({size} bytes): "
                "documentation, not data")
    return f"README, licence or notes beside the data ({size} bytes): documentation, not data"


register_aux(AuxSpec(format="documentation", kind="documentation", sniff=sniff_documentation,
                     describe=describe_documentation))
