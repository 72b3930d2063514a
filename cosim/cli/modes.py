"""``mr-cosim modes``: the undamped natural frequencies and mode shapes of the 7-DOF
vehicle (paper Sec. II.D), from ``vehicle_fmu.physics.modal_analysis``; the command alone
(the computing is the vehicle's physics)."""
from __future__ import annotations

import json


def add_parser(sub) -> None:
    p = sub.add_parser("modes", help="undamped natural frequencies and mode shapes",
                       description="The undamped natural frequencies and mode shapes of the "
                                   "7-DOF vehicle with the paper's parameters (Sec. II.D).")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_modes)


def _cmd_modes(args) -> int:
    from vehicle_fmu.physics import modal_analysis
    modes = modal_analysis()
    if args.json:
        print(json.dumps({"frequencies_hz": [m.frequency_hz for m in modes],
                          "modes": [m.label for m in modes]}))
        return 0
    names = ("z_g", "theta", "phi", "z_us_FL", "z_us_FR", "z_us_RL", "z_us_RR")
    print("Undamped natural frequencies of the 7-DOF vehicle (paper Sec. II.D)")
    print(f"{'#':>2} {'f [Hz]':>8}  {'mode':<26}" + "".join(f"{n:>9}" for n in names))
    for k, m in enumerate(modes, 1):
        print(f"{k:>2} {m.frequency_hz:8.3f}  {m.label:<26}"
              + "".join(f"{v:9.3f}" for v in m.shape))
    print("mode shapes normalised to a largest entry of 1 (m for heave and wheels, rad for "
          "pitch and roll)")
    return 0
