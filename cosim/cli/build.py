"""``mr-cosim build``: the FMUs (`cosim.build.python_fmus`), the SSP systems
(`cosim.car.system`) and, with a C compiler, the native twins (`cosim.build.native`) into
``fmus/``; only what changed since the last build."""
from __future__ import annotations

from pathlib import Path

from cosim.build.native import build_native_all
from cosim.build.python_fmus import DEFAULT_ROAD, build_all, build_road_system
from cosim.car.road import generate_road
from cosim.car.system import build_system_ssp
from cosim.cli.common import DEFAULT_FMU_DIR


def add_parser(sub) -> None:
    """``mr-cosim build``."""
    p = sub.add_parser("build", help="build the FMUs into fmus/ (only what changed)",
                       description="Build the four FMUs with pythonfmu, the SSP systems "
                                   "FullVehicle.ssp and FullVehicleRoad.ssp, and, with a C "
                                   "compiler, the native twins into fmus/native/ and their "
                                   "systems; only what changed since the last build.")
    p.add_argument("--out", default=str(DEFAULT_FMU_DIR), help="output folder (default: fmus)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--road-mode", default=DEFAULT_ROAD["mode"],
                   choices=("delayed", "independent", "coherent"),
                   help="the road the self-contained FullVehicleRoad.ssp (and its native "
                        "twin) plays back: ISO 8608 class D, 40 km/h, seed 1, 20 s, with the "
                        "rear wheels on the front tracks delayed (default, the paper's), four "
                        "independent tracks, or coherent left and right tracks")
    p.set_defaults(func=_cmd_build)


def _cmd_build(args) -> int:
    out = Path(args.out)
    build_all(out, force=args.force)
    path, written = build_system_ssp(out)
    print(f"{'built     ' if written else 'up to date'} {path}")
    road = None
    if args.road_mode != DEFAULT_ROAD["mode"]:
        road = generate_road(**{**DEFAULT_ROAD, "mode": args.road_mode})
    build_road_system(out, road=road, force=args.force)
    build_native_all(out, force=args.force)
    return 0
