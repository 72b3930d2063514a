"""What the commands of ``mr-cosim`` share: the default folders, reading ``--system``,
``--set`` and ``--replace``. One grammar each, for every command that takes them."""
from __future__ import annotations

import argparse
from pathlib import Path

from cosim.car.constants import DEFAULT_SYSTEM  # noqa: F401  (what --system defaults to)
from cosim.errors import UsageError

DEFAULT_FMU_DIR = DEFAULT_SYSTEM.parent


def system_path(path: str) -> str:
    """The SSP to run; a missing default names the folder looked in and what builds it."""
    p = Path(path)
    if not p.exists():
        default = p == DEFAULT_FMU_DIR / p.name
        hint = (f"; run mr-cosim build in {Path.cwd()} first (it writes {p}), or give "
                "--system" if default else "")
        raise FileNotFoundError(f"no system file {p.absolute()}{hint}")
    return path


def split_assignment(item: str, option: str = "--set", form: str = "NAME=VALUE",
                     dotted: bool = False) -> tuple:
    """``NAME=VALUE`` as ``(name, value)``, both stripped: the one grammar of ``--set`` (in
    ``run`` the value is one value, read as the variable's type; in ``sweep`` it may be a
    list or a range) and of ``--replace``. ``dotted``: the name must be
    ``component.variable``."""
    name, eq, value = str(item).partition("=")
    name = name.strip()
    if not eq or not name or (dotted and "." not in name):
        raise UsageError(f"{option} expects {form} but was {item!r}")
    return name, value.strip()


def parse_set(items) -> dict:
    """``--set component.variable=value`` as ``{name: Text(value)}``: the value is read as
    the variable's type when the run checks it (cosim.engine.params)."""
    from cosim.engine.params import Text
    return {name: Text(value) for name, value in
            (split_assignment(i, form="component.variable=value", dotted=True)
             for i in items or ())}


def parse_replace(items) -> dict:
    """``--replace component=PATH.fmu`` as ``{component: path}``."""
    return dict(split_assignment(i, "--replace", "COMPONENT=PATH.fmu") for i in items or ())


class Given(argparse.Action):
    """An option's value, stored as argparse stores it, and its name noted in the
    namespace's ``given`` set: what was given on the command line, told apart from a
    default that happens to be the same (a road option on a system without a road)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        given = set(getattr(namespace, "given", None) or ())
        given.add(self.dest)
        namespace.given = given


def given_options(args, dests) -> list:
    """``["--road-class A", ...]``: those of ``dests`` given on the command line (`Given`)."""
    given = getattr(args, "given", None) or ()
    return [f"--{d.replace('_', '-')} {getattr(args, d)}" for d in dests if d in given]
