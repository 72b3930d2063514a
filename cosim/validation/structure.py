"""The FMI 2.0.4 rules on ModelStructure (§2.2.8) and on derivatives (§2.2.7), one function
per check: ``(problems, message when there are none)``. One reason to change: how these
rules are read from the standard.
"""
from __future__ import annotations

from typing import List, Optional, Tuple

from cosim.validation.model import Model, Unknown, Var, as_int


def _states(m: Model) -> List[Var]:
    """The continuous-time states: the targets of derivative of the Derivatives list."""
    states = []
    for u in m.unknowns.get("Derivatives") or []:
        d = m.var(as_int(u.index_text) or 0)
        target = m.var(as_int(d.attrs.get("derivative")) or 0) if d is not None else None
        if target is not None:
            states.append(target)
    return states


def check_derivatives(m: Model):
    """The check "derivatives": ``(problems, message when there are none)``."""
    problems = []
    n = len(m.variables)
    for v in m.variables:
        text = v.attrs.get("derivative")
        if text is None:
            continue
        idx = as_int(text)
        if idx is None or not 1 <= idx <= n:
            problems.append(f"{v.where()}: derivative=\"{text}\" points nowhere (it must be "
                            f"between 1 and {n}, the number of variables)")
            continue
        target = m.var(idx)
        if target is v:
            problems.append(f"{v.where()}: derivative=\"{text}\" is the variable itself")
        elif target.kind != "Real":
            problems.append(f"{v.where()}: derivative=\"{text}\" is {target.where()}, a "
                            f"variable of type {target.kind} (a derivative is of a Real)")
    listed = m.unknowns.get("Derivatives") or []
    for u in listed:
        d = m.var(as_int(u.index_text) or 0)
        if d is None:
            continue  # reported by the model structure check
        if "derivative" not in d.attrs:
            problems.append(f"Derivatives (line {u.line}) lists {d.where()}, which has no "
                            "derivative attribute (it does not say which state it is the "
                            "derivative of)")
            continue
        target = m.var(as_int(d.attrs["derivative"]) or 0)
        if target is not None and target is not d and target.kind == "Real":
            if target.causality not in ("local", "output"):
                problems.append(f"{target.where()}, a continuous-time state (derivative "
                                f"{d.name}), has causality \"{target.causality}\" (a state "
                                "has causality local or output)")
            if target.variability != "continuous":
                problems.append(f"{target.where()}, a continuous-time state, has variability "
                                f"\"{target.variability}\"")
    k = len(listed)
    return problems, (f"{k} state derivative{'s' if k != 1 else ''} listed, each with its "
                      "state" if k else "no state derivatives listed; every derivative "
                      "attribute points at a Real variable")


def _unknown_index(m: Model, u: Unknown, problems: List[str]) -> Optional[Var]:
    idx = as_int(u.index_text)
    n = len(m.variables)
    if idx is None or not 1 <= idx <= n:
        problems.append(f"{u.list_name} (line {u.line}): Unknown index=\"{u.index_text}\" points "
                        f"nowhere (it must be between 1 and {n}, the number of variables)")
        return None
    return m.var(idx)


def check_model_structure(m: Model):
    """The check "model structure": ``(problems, message when there are none)``."""
    problems = []
    n = len(m.variables)
    states = {id(v) for v in _states(m)}
    for list_name in ("Outputs", "Derivatives", "InitialUnknowns"):
        seen = set()
        for u in m.unknowns.get(list_name) or []:
            v = _unknown_index(m, u, problems)
            if v is None:
                continue
            if list_name != "InitialUnknowns":  # its own check says so
                if v.index in seen:
                    problems.append(f"{list_name} (line {u.line}) lists {v.where()} twice")
                seen.add(v.index)
            where = f"{list_name}/Unknown {v.name!r} (line {u.line})"
            deps = None
            if u.deps_text is not None:
                deps = []
                for item in u.deps_text.split():
                    j = as_int(item)
                    if j is None or not 1 <= j <= n:
                        problems.append(f"{where}: dependency \"{item}\" points nowhere (1 "
                                        f"to {n})")
                    else:
                        deps.append(j)
                if deps != sorted(set(deps)):
                    problems.append(f"{where}: dependencies \"{u.deps_text}\" are not in "
                                    "ascending order (or repeat an index)")
                for j in deps:
                    k = m.var(j)
                    if k.combination() is None:
                        continue  # an illegal causality/variability: reported there
                    if list_name == "InitialUnknowns":
                        known = (k.causality in ("input", "independent")
                                 or k.effective_initial() == "exact")
                        what = "an input, a variable with initial=\"exact\" or the " \
                               "independent variable"
                    else:
                        known = k.causality in ("input", "independent") or id(k) in states \
                            or k.causality in _PARAMETERS  # "dependencies on parameters"
                        what = "an input, a continuous-time state or the independent variable"
                    if not known:
                        problems.append(f"{where}: dependency {j} ({k.name}, {k.causality}) is "
                                        f"not a Known ({what})")
            if u.kinds_text is not None:
                kinds = u.kinds_text.split()
                if u.deps_text is None:
                    problems.append(f"{where}: dependenciesKind without dependencies")
                elif deps is not None and len(kinds) != len(u.deps_text.split()):
                    problems.append(f"{where}: {len(kinds)} dependenciesKind for "
                                    f"{len(u.deps_text.split())} dependencies")
                if list_name == "InitialUnknowns":
                    bad = [k for k in kinds if k not in ("dependent", "constant")]
                    if bad:
                        problems.append(f"{where}: dependenciesKind {', '.join(bad)}: only "
                                        "\"dependent\" and \"constant\" are allowed in "
                                        "InitialUnknowns")
    outputs = [v for v in m.variables if v.causality == "output"]
    listed = set()
    for u in m.unknowns.get("Outputs") or []:
        idx = as_int(u.index_text)
        v = m.var(idx) if idx is not None else None
        if v is None:
            continue
        listed.add(v.index)
        if v.causality != "output":
            problems.append(f"Outputs (line {u.line}) lists {v.where()}, which has causality "
                            f"\"{v.causality}\" (only outputs belong there)")
    for v in outputs:
        if v.index not in listed:
            problems.append(f"the output {v.where()} is not listed under ModelStructure/Outputs "
                            "(every output must be)")
    return problems, f"{len(outputs)} output{'s' if len(outputs) != 1 else ''} listed; every " \
                     "index and dependency points at a variable that may be there"


_PARAMETERS = ("parameter", "calculatedParameter")


def check_parameter_dependencies(m: Model):
    """Outputs and Derivatives whose dependencies list a parameter (not a Known of
    §2.2.8 there, a warning); InitialUnknowns that depend on a parameter with
    initial=exact are named in the message (a Known in Initialization Mode)."""
    n = len(m.variables)
    problems, initial = [], []
    for list_name in ("Outputs", "Derivatives", "InitialUnknowns"):
        for u in m.unknowns.get(list_name) or []:
            v = m.var(as_int(u.index_text) or 0)
            if v is None or u.deps_text is None:
                continue  # an index that points nowhere: the model structure check
            deps = [m.var(j) for j in (as_int(d) for d in u.deps_text.split())
                    if j is not None and 1 <= j <= n]
            params = [k for k in deps if k.causality in _PARAMETERS]
            if not params:
                continue
            names = ", ".join(f"{k.name} ({k.causality})" for k in params)
            if list_name == "InitialUnknowns":
                exact = [k for k in params if k.effective_initial() == "exact"]
                if exact:
                    initial.append(f"{v.name} on " + ", ".join(k.name for k in exact))
                continue  # a calculatedParameter there: the model structure check
            problems.append(f"{list_name}/Unknown {v.name!r} (line {u.line}) depends on "
                            f"{names}: the Knowns of {list_name} are inputs, continuous "
                            "states and the independent variable")
    if problems:
        return problems, ""
    text = "no Outputs or Derivatives dependency on a parameter"
    if initial:
        text += ("; InitialUnknowns depend on parameters with initial=exact, Knowns in "
                 "Initialization Mode: " + "; ".join(initial))
    return [], text


def _initial_unknowns(m: Model) -> Tuple[set, List[int]]:
    """(the indices §2.2.8 defines as initial unknowns, the indices listed)."""
    expected = {v.index for v in m.variables
                if (v.causality == "output" and v.effective_initial() in ("approx", "calculated"))
                or v.causality == "calculatedParameter"}
    for u in m.unknowns.get("Derivatives") or []:
        d = m.var(as_int(u.index_text) or 0)
        if d is None:
            continue
        for v in (d, m.var(as_int(d.attrs.get("derivative")) or 0)):
            if v is not None and v.effective_initial() in ("approx", "calculated"):
                expected.add(v.index)
    listed = []
    for u in m.unknowns.get("InitialUnknowns") or []:
        idx = as_int(u.index_text)
        if idx is not None and m.var(idx) is not None:
            listed.append(idx)
    return expected, listed


def check_initial_unknowns(m: Model):
    """The check "initial unknowns": ``(problems, message when there are none)``."""
    problems = []
    expected, listed = _initial_unknowns(m)
    dupes = sorted({i for i in listed if listed.count(i) > 1})
    for i in dupes:
        problems.append(f"InitialUnknowns lists {m.var(i).where()} more than once")
    if listed != sorted(listed) and not dupes:
        problems.append("InitialUnknowns is not ordered by variable index")
    for i in sorted(set(listed) - expected):
        v = m.var(i)
        problems.append(f"InitialUnknowns lists {v.where()} ({v.causality}, initial="
                        f"{v.effective_initial()}), which is not an initial unknown")
    n = len(listed)
    return problems, f"{n} initial unknown{'s' if n != 1 else ''} listed, each one, once, in " \
                     "index order"


def check_initial_unknowns_complete(m: Model):
    """The check "initial unknowns complete": ``(problems, message when there are none)``."""
    expected, listed = _initial_unknowns(m)
    missing = sorted(expected - set(listed))
    if not missing:
        return [], f"all {len(expected)} initial unknown{'s' if len(expected) != 1 else ''} " \
                   "listed"
    what = "there is no InitialUnknowns element" if m.unknowns.get("InitialUnknowns") is None \
        else "InitialUnknowns does not list them"
    return [f"{m.var(i).where()} ({m.var(i).causality}, initial="
            f"{m.var(i).effective_initial()}) is an initial unknown, but {what}"
            for i in missing], ""
