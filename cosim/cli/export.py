"""``mr-cosim export-system``: the system of an SSP as one FMU (`cosim.build.export`)."""
from __future__ import annotations

import argparse
from pathlib import Path

from cosim.build.export import DEFAULT_STEP, export_system
from cosim.engine.lifecycle import OutputFolder


def _cmd_export_system(args) -> int:
    """A bad scenario, system or step raises ValueError (SystemDescriptionError is one) or
    FileNotFoundError, which ``mr-cosim``'s main reports as ``mr-cosim export-system:
    error: ...`` with exit status 2."""
    with OutputFolder(Path(args.out).absolute().parent, command="mr-cosim export-system"):
        # the folder it writes into, as every command that writes takes it
        path = export_system(args.out, system=args.system, scenario=args.scenario,
                             step=args.step, native=args.native)
    print(f"wrote {path}")
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``export-system`` on the ``mr-cosim`` sub-command parsers."""
    p = subparsers.add_parser(
        "export-system",
        help="the whole car (vehicle, four dampers, controller) as one FMU (fmpy container "
             "FMU) with the road as inputs",
        description="Write the system of an SSP as one FMI 2.0 co-simulation FMU (fmpy's "
                    "container FMU): inputs road_FL..road_RR, every component output, "
                    "every component parameter (component.variable) with the scenario's "
                    "values. The container steps the components Jacobi-style, in one thread. "
                    "--native packs the native (C) twins: the FMU then needs no Python.")
    p.add_argument("--out", required=True, help="the .fmu file to write")
    p.add_argument("--scenario", default="combined",
                   help="parameter set whose values the FMU starts with (default combined)")
    p.add_argument("--system", default=None,
                   help="SSP system to export (default fmus/FullVehicle.ssp, with --native "
                        "fmus/FullVehicleNative.ssp)")
    p.add_argument("--native", action="store_true",
                   help="pack the native (C) twins (fmus/native, FullVehicleNative.ssp): the "
                        "FMU written needs no Python interpreter; a system with a Python "
                        "FMU is refused")
    p.add_argument("--step", type=float, default=DEFAULT_STEP,
                   help="the container's fixed internal step [s] (default 0.001); a host's "
                        "communication step must be a multiple of it")
    p.set_defaults(func=_cmd_export_system)
    return p
