"""``mr-cosim modes``: the undamped natural frequencies and mode shapes of the 7-DOF
vehicle (paper Sec. II.D), from ``vehicle_fmu.physics.modal_analysis``; the command alone
(the computing is the vehicle's physics)."""
from __future__ import annotations

import json


def add_parser(sub) -> None:
    p = sub.add_parser("modes", help="undamped natural frequencies and mode shapes",
                       description="The undamped natural frequencies and mode shapes of the "
                                   "7-DOF vehicle with the paper's parameters (Sec. II.D).")
    p.add_argument("--json", action="store_true",
                   help="print JSON: frequencies_hz, modes (the labels), dofs, dof_units and "
                        "shapes (one per mode, over dofs, as the text shows them)")
    p.set_defaults(func=_cmd_modes)


def _cmd_modes(args) -> int:
    from vehicle_fmu.physics import DOF_NAMES, modal_analysis
    modes = modal_analysis()
    names = DOF_NAMES
    if args.json:
        units = ["rad" if n in ("theta", "phi") else "m" for n in names]
        print(json.dumps({"frequencies_hz": [m.frequency_hz for m in modes],
                          "modes": [m.label for m in modes], "dofs": list(names),
                          "dof_units": units,
                          "shapes": [[float(v) for v in m.shape] for m in modes],
                          "normalisation": "largest |entry| of each shape is 1"}))
        return 0
    print("Undamped natural frequencies of the 7-DOF vehicle (paper Sec. II.D)")
    print(f"{'#':>2} {'f [Hz]':>8}  {'mode':<26}" + "".join(f"{n:>9}" for n in names))
    for k, m in enumerate(modes, 1):
        print(f"{k:>2} {m.frequency_hz:8.3f}  {m.label:<26}"
              + "".join(f"{v:9.3f}" for v in m.shape))
    print("mode shapes normalised to a largest entry of 1 (m for heave and wheels, rad for "
          "pitch and roll)")
    return 0
