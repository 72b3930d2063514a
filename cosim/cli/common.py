"""What the commands of ``mr-cosim`` share: the default folders, reading ``--system``,
``--set`` (with the car's sweep names) and ``--replace``. One grammar each, for every command that takes them."""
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


def parse_set(items, is_car: bool = False, system=None) -> dict:
    """``--set`` as ``{component.variable: Text(value)}``, each value read as the variable's
    type when the run checks it (cosim.engine.params); on the car its sweep names too
    (`cosim.car.constants.SWEEP_ALIASES`: alpha, strategy, i_max; damper.X for the four
    dampers), expanded as a sweep expands them (`cosim.runs.spec.fmu_parameters`)."""
    from cosim.car.constants import SWEEP_ALIASES
    from cosim.engine.params import Text
    from cosim.runs.spec import fmu_parameters
    names = ", ".join(SWEEP_ALIASES) + ", damper.<variable>"
    out = {}
    for item in items or ():
        name, value = split_assignment(item, form="component.variable=value or, on the car, "
                                                  f"one of {names}=value")
        car_name = name in SWEEP_ALIASES or name.startswith("damper.")
        if car_name and is_car:
            out.update(fmu_parameters({name: Text(value)}))
        elif name in SWEEP_ALIASES:
            raise UsageError(f"--set {item}: {name!r} is a name of the car's ({names}), and "
                             f"{system} is not the car; name the variable as "
                             "component.variable")
        elif "." not in name:
            raise UsageError(f"--set expects component.variable=value or, on the car, one "
                             f"of {names}=value but was {item!r}")
        else:
            out[name] = Text(value)
    return out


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
