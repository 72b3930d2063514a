"""``mr-cosim damper-loops``: the command line of the paper's Fig. 3
(`cosim.figures.damper_loops`)."""
from __future__ import annotations

import math
from pathlib import Path

from cosim.errors import UsageError


def add_parser(sub) -> None:
    """``mr-cosim damper-loops``."""
    from cosim.figures.style import add_figure_options
    p = sub.add_parser("damper-loops", help="force-displacement and force-velocity loops "
                                            "(the paper's Fig. 3) as a figure and CSV",
                       description="The MR damper's force against displacement and velocity "
                                   "under harmonic excitation x = A sin(2 pi f t), at 0 to "
                                   "1 A in 0.25 A steps (the paper's Fig. 3).")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--amplitude", type=float, default=0.004,
                   help="amplitude [m] (default 0.004)")
    p.add_argument("--frequency", type=float, default=4.0, help="frequency [Hz] (default 4)")
    add_figure_options(p)
    p.set_defaults(func=_cmd_damper_loops)


def _cmd_damper_loops(args) -> int:
    from cosim.figures.style import check_dpi
    for name, value, unit in (("--amplitude", args.amplitude, "m"),
                              ("--frequency", args.frequency, "Hz")):
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{name} must be a finite number > 0 {unit} but was {value:g}")
    from cosim.figures.damper_loops import write_loops
    paths = write_loops(Path(args.out), amplitude=args.amplitude, frequency=args.frequency,
                        format=args.format, dpi=check_dpi(args.dpi))
    print(f"wrote {paths['csv']}\nwrote {paths['figure']}")
    return 0
