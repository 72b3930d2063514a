"""What the commands of ``mr-cosim`` share: the default folders, reading ``--system``,
``--set`` and ``--replace``. One grammar each, for every command that takes them."""
from __future__ import annotations

from pathlib import Path

from cosim.errors import UsageError

DEFAULT_FMU_DIR = Path("fmus")
DEFAULT_SYSTEM = DEFAULT_FMU_DIR / "FullVehicle.ssp"


def system_path(path: str) -> str:
    """The SSP to run; a missing default names the folder looked in and what builds it."""
    p = Path(path)
    if not p.exists():
        default = p == DEFAULT_FMU_DIR / p.name
        hint = (f"; run mr-cosim build in {Path.cwd()} first (it writes {p}), or give "
                "--system" if default else "")
        raise FileNotFoundError(f"no system file {p.absolute()}{hint}")
    return path


def parse_set(items) -> dict:
    """``--set component.variable=value`` as ``{name: Text(value)}``: the value is read as
    the variable's type when the run checks it (cosim.params)."""
    from cosim.params import Text
    out = {}
    for item in items or ():
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise UsageError(f"--set expects component.variable=value but was {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = Text(value.strip())
    return out


def parse_replace(items) -> dict:
    out = {}
    for item in items or ():
        if "=" not in item:
            raise UsageError(f"--replace expects COMPONENT=PATH.fmu but was {item!r}")
        name, path = item.split("=", 1)
        out[name.strip()] = path.strip()
    return out
