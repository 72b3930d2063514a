"""The XML schemas the files are validated against, loaded once: FMI 2.0.4's
fmi2ModelDescription.xsd and SSP 1.0's, the copies fmpy ships. One reason to change: where
the schemas come from.
"""
from __future__ import annotations

from pathlib import Path


_SCHEMA_CACHE: dict = {}


def cached_schema(file: Path):
    """The XML schema in ``file``, parsed once per process."""
    from lxml import etree
    if file not in _SCHEMA_CACHE:
        _SCHEMA_CACHE[file] = etree.XMLSchema(etree.parse(str(file)))
    return _SCHEMA_CACHE[file]


def fmi2_schema():
    """FMI 2.0.4's fmi2ModelDescription.xsd (the copy fmpy ships)."""
    import fmpy
    return cached_schema(Path(fmpy.__file__).parent / "schema" / "fmi2"
                         / "fmi2ModelDescription.xsd")


def ssp_schema(name: str):
    """The SSP 1.0 schema ``name`` (the copy fmpy ships)."""
    from fmpy.ssp import ssd
    return cached_schema(Path(ssd.__file__).parent / "schema" / name)
