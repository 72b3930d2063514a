"""Variable tables of the FMUs in Markdown, generated from the slaves' ``VARIABLES`` tables.

The README's tables are this module's output (``mr-cosim variables``); a test keeps them
in step with the code.
"""
from __future__ import annotations

import importlib
import math

from cosim.build import FMUS
from fmi_slave_support import item_list


def _slave_class(spec):
    return getattr(importlib.import_module(f"{spec.package}.{spec.script}"), spec.class_name)


def variable_table(class_name: str) -> str:
    """Markdown table: name, causality, unit, start, range (an enumeration: its items),
    description."""
    spec = next(s for s in FMUS if s.class_name == class_name)
    cls = _slave_class(spec)
    instance = cls(instance_name="docs")
    registered = {v.name: v for v in instance.vars.values()}
    rows = ["| name | causality | unit | start | range | description |",
            "|---|---|---|---|---|---|"]
    for var in cls.VARIABLES:
        start = ""
        if var.causality in ("parameter", "input"):
            value = registered[var.name].getter()
            start = str(value).lower() if isinstance(value, bool) else f"{float(value):g}"
        if var.enumeration is not None:  # the items, by name (what --set takes) and value
            start = next(f"{i.name} ({i.value})" for i in var.enumeration.items
                         if i.value == value)
            span = item_list(var.enumeration)
        elif var.min is not None or var.max is not None:
            # a min of the next double above 0 declares "> 0" (FMI's min is inclusive)
            above_zero = var.min is not None and var.min == math.nextafter(0.0, 1.0)
            lo = "" if var.min is None else ("0" if above_zero else f"{var.min:g}")
            hi = "" if var.max is None else f"{var.max:g}"
            span = f"{'(' if above_zero else '['}{lo}, {hi}]"
        else:
            span = ""
        rows.append(f"| `{var.name}` | {var.causality} | {var.unit or ''} | {start} | {span} | "
                    f"{var.description} |")
    return "\n".join(rows)


def fmu_names() -> list:
    return [s.class_name for s in FMUS]
