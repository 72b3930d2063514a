"""What the Python FMUs (`cosim.build.python_fmus`) and their native twins
(`cosim.build.native`) share: the build record an FMU carries (``resources/build_info.json``:
the hash of what it was built from, `built_hash`, `read_build_info`), the project's version
that goes into it and into the model descriptions (`project_version`), and how a model
description is written (`xml_bytes`).

One reason to change: how a built FMU records what it was built from and how its XML is
written. Both builds hash this module's source with their own (a change here rebuilds them).
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

__all__ = ["BUILD_INFO", "project_version", "built_hash", "read_build_info", "xml_bytes"]

#: The build record inside every FMU the project builds.
BUILD_INFO = "resources/build_info.json"


def project_version() -> str:
    """The installed version of mr-suspension-cosim, ``0+unknown`` in a source tree that is
    not installed (`cosim.__version__`, the one place that reads it)."""
    import cosim
    return cosim.__version__


def built_hash(path: Path):
    """The ``source_hash`` of the build record of the FMU at ``path``; None where there is no
    FMU, no record or no hash in it."""
    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read(BUILD_INFO))["source_hash"]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def read_build_info(path: Path) -> dict:
    """The build record of the FMU at ``path``."""
    with zipfile.ZipFile(path) as z:
        return json.loads(z.read(BUILD_INFO))


def xml_bytes(root: ET.Element) -> bytes:
    """A model description as its file's bytes: whitespace-only text dropped, indented by
    two spaces, UTF-8 with the XML declaration and a final newline."""
    for elem in root.iter():
        if elem.text is not None and not elem.text.strip():
            elem.text = None
        elem.tail = None
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
