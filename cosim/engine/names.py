"""The names of a system's variables, and the one "did you mean". Its one reason to change:
how a variable is named (``component.variable``) and how a wrong name is answered.

Shared by the SSP reader and checks (`cosim.engine.ssp`), the execution, the validator and
the commands.
"""
from __future__ import annotations

import difflib
from typing import Iterable, Optional, Tuple

__all__ = ["split_name", "parameter_key", "did_you_mean"]


def split_name(name: str) -> Tuple[Optional[str], str]:
    """``"damper_FL.passive"`` -> ``("damper_FL", "passive")``; no dot -> ``(None, name)``."""
    element, dot, rest = name.partition(".")
    return (element, rest) if dot else (None, name)


def parameter_key(key) -> Tuple[Optional[str], str]:
    """An override's key, ``"component.variable"`` (`split_name`) or a ``(component,
    variable)`` pair."""
    return split_name(key) if isinstance(key, str) else tuple(key)


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` with the candidate closest to ``name``, or ``""`` when none
    is close (difflib, cutoff 0.6): the tail of a message about an unknown name."""
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""
