"""What a connection does to the value it carries, and the order the connections suggest.

Read from the system (`cosim.engine.ssp.System`) and the FMUs' model descriptions, no FMU
loaded:

- `connection_maps`: the affine map ``end = a * start + b`` of every Real connection whose
  two connectors have different units (converted through their SI base units, FMI 2.0
  §2.2.2 ``BaseUnit``: ``base = factor * value + offset``) or that carries an
  ``ssc:LinearTransformation`` (``end = factor * start_in_end_unit + offset``: SSP 1.0
  applies the unit conversion first, ``SystemStructureCommon.xsd``), with a located problem
  for units of different dimensions or a unit without a definition;
- `unconnected_inputs`: FMU inputs that no connection drives: they keep their start values
  (FMI 2.0 §4.2.1, SSP 1.0 leave an input free);
- `held`: the connections whose value is held over a step, never extrapolated: every
  Integer, Boolean, String and Enumeration, and Reals of discrete variability;
- `feedthrough_order`: a Gauss-Seidel order in which every component steps after the
  components that feed its direct-feedthrough inputs (``ModelStructure/Outputs``).

Nothing here knows the vehicle.
"""
from __future__ import annotations

from typing import Dict, List, Mapping, Optional, Sequence, Tuple

__all__ = ["connection_maps", "unconnected_inputs", "held", "feedthrough_order",
           "unit_definitions", "TYPE_RANK"]

#: The order of the FMI 2.0 types in a slave's inputs and outputs: the master sets and gets
#: each type with its own call (fmi2SetReal, fmi2SetInteger, ...), Reals first.
TYPE_RANK = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2, "String": 3}

_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

Key = Tuple[Optional[str], str]


def unit_definitions(model_description) -> Dict[str, dict]:
    """``{unit name: {"kg": .., ..., "factor": .., "offset": ..}}`` of an FMU's
    ``UnitDefinitions`` (a unit without ``BaseUnit`` is left out: it cannot be converted)."""
    out = {}
    for unit in getattr(model_description, "unitDefinitions", None) or ():
        base = unit.baseUnit
        if base is None:
            continue
        out[unit.name] = {**{e: int(getattr(base, e) or 0) for e in _EXPONENTS},
                          "factor": float(base.factor), "offset": float(base.offset)}
    return out


def _variable_unit(var) -> Optional[str]:
    unit = getattr(var, "unit", None)
    if unit is None and getattr(var, "declaredType", None) is not None:
        unit = getattr(var.declaredType, "unit", None)
    return unit or None


def connection_maps(system, variables: Mapping, definitions: Mapping
                    ) -> Tuple[Dict[Key, Tuple[float, float]], list]:
    """``({(end element, end connector): (a, b)}, [Problem, ...])``: the affine map of each
    Real connection that changes its value (identity maps are left out).

    ``variables``: ``{component: {name: fmpy ModelVariable}}``; ``definitions``:
    ``{component: unit_definitions(its model description)}``. A connector's unit is the one
    its SSD connector declares, else its FMU variable's; it is defined by the SSD's
    ``ssd:Units``, else by its FMU's ``UnitDefinitions`` (for a system connector: by the
    FMU at the other end). Where the two units differ (and ``suppressUnitConversion`` is
    not set), both must be defined, with the same base-unit exponents."""
    from cosim.engine.ssp.model import Problem
    maps: Dict[Key, Tuple[float, float]] = {}
    problems: list = []
    declared = getattr(system, "connector_units", {}) or {}
    ssd_units = getattr(system, "units", {}) or {}

    def unit_of(element, connector, other_element):
        unit = (declared.get(element) or {}).get(connector)
        var = None if element is None else (variables.get(element) or {}).get(connector)
        if unit is None and var is not None:
            unit = _variable_unit(var)
        if unit is None:
            return None, None
        definition = ssd_units.get(unit)
        if definition is None:
            owner = element if element is not None else other_element
            definition = (definitions.get(owner) or {}).get(unit)
        return unit, definition

    for conn in system.connections:
        if conn.end_element is None:
            continue
        end_var = (variables.get(conn.end_element) or {}).get(conn.end_connector)
        start_var = None if conn.start_element is None else \
            (variables.get(conn.start_element) or {}).get(conn.start_connector)
        if end_var is None or end_var.type != "Real" or \
                (start_var is not None and start_var.type != "Real"):
            continue
        a, b = 1.0, 0.0
        if not conn.suppress_unit_conversion:
            su, sdef = unit_of(conn.start_element, conn.start_connector, conn.end_element)
            eu, edef = unit_of(conn.end_element, conn.end_connector, conn.start_element)
            if su is not None and eu is not None and su != eu:
                missing = [u for u, d in ((su, sdef), (eu, edef)) if d is None]
                if missing:
                    problems.append(Problem(conn.end_element, conn.end_connector, (
                        f"cannot convert {conn.start} [{su}] into {conn.end} [{eu}]: unit "
                        f"{missing[0]!r} has no definition with a BaseUnit (in the SSD's "
                        f"Units or the FMU's UnitDefinitions) (in connection {conn})")))
                    continue
                if any(sdef[e] != edef[e] for e in _EXPONENTS):
                    problems.append(Problem(conn.end_element, conn.end_connector, (
                        f"units of different dimensions: {conn.start} is in {su} "
                        f"({_dimension(sdef)}), {conn.end} in {eu} ({_dimension(edef)}) "
                        f"(in connection {conn})")))
                    continue
                # base = f_s * x + o_s = f_e * y + o_e  ->  y = (f_s / f_e) x + (o_s - o_e) / f_e
                a = sdef["factor"] / edef["factor"]
                b = (sdef["offset"] - edef["offset"]) / edef["factor"]
        a, b = conn.factor * a, conn.factor * b + conn.offset
        if (a, b) != (1.0, 0.0):
            maps[(conn.end_element, conn.end_connector)] = (a, b)
    return maps, problems


def _dimension(definition: dict) -> str:
    parts = [f"{e}^{definition[e]}" if definition[e] != 1 else e
             for e in _EXPONENTS if definition[e]]
    return "·".join(parts) or "dimensionless"


def unconnected_inputs(system, variables: Mapping) -> List[Tuple[str, str, object]]:
    """``[(component, input, start value), ...]``: FMU inputs no connection drives, in the
    SSD's order; they keep their start values."""
    driven = {(c.end_element, c.end_connector) for c in system.connections}
    out = []
    for comp in system.components:
        for var in (variables.get(comp.name) or {}).values():
            if var.causality == "input" and (comp.name, var.name) not in driven:
                out.append((comp.name, var.name, typed_start(var)))
    return out


def typed_start(var):
    """A variable's start value as its type (fmpy keeps the XML's text), None if none."""
    text = var.start
    if text is None or not isinstance(text, str):
        return text
    if var.type == "Real":
        return float(text)
    if var.type in ("Integer", "Enumeration"):
        return int(text)
    if var.type == "Boolean":
        return text.strip() in ("true", "1")
    return text


def held(source_var) -> bool:
    """Whether a value from ``source_var`` (an FMU variable, or None for a system input) is
    held over a step rather than extrapolated: every type but Real, and a Real of discrete
    variability (FMI 2.0 §2.2.7: it changes only at events, here at communication points)."""
    if source_var is None:
        return False
    return source_var.type != "Real" or source_var.variability in ("discrete", "fixed",
                                                                   "tunable", "constant")


def feedthrough_order(system, model_descriptions: Mapping) -> Tuple[str, ...]:
    """A Gauss-Seidel order from the FMUs' direct feedthrough.

    Component B must step after component A when a connection A.y -> B.u ends in an input
    u on which some output of B depends directly (``ModelStructure/Outputs``; an output
    without a ``dependencies`` attribute depends on every input, FMI 2.0 §2.2.8): then B's
    outputs at t_k+1 see A's output of t_k+1. The order is a topological sort of those
    edges, ties taken in the SSD's order; where the edges form a loop (an algebraic loop
    across FMUs), the component of the loop that comes first in the SSD steps first."""
    names = [c.name for c in system.components]
    position = {n: i for i, n in enumerate(names)}
    feedthrough: Dict[str, object] = {}
    for name in names:
        md = model_descriptions[name]
        inputs = {v.name for v in md.modelVariables if v.causality == "input"}
        deps = set()
        for out in md.outputs:
            if out.dependencies is None:
                deps = inputs
                break
            deps |= {d.name for d in out.dependencies if d.name in inputs}
        feedthrough[name] = deps
    after: Dict[str, set] = {n: set() for n in names}  # B -> {A, ...} that B waits for
    for conn in system.connections:
        a, b = conn.start_element, conn.end_element
        if a is None or b is None or a == b:
            continue
        if conn.end_connector in feedthrough[b]:
            after[b].add(a)
    order: List[str] = []
    left = list(names)
    while left:
        ready = [n for n in left if not (after[n] - set(order))]
        pick = ready[0] if ready else min(left, key=position.get)
        order.append(pick)
        left.remove(pick)
    return tuple(order)


def type_sorted(names: Sequence[str], variables: Mapping) -> List[str]:
    """``names`` in the order the master sets or gets them: by type (`TYPE_RANK`), stable."""
    return sorted(names, key=lambda n: TYPE_RANK[variables[n].type])
