"""The car's constants: its corners and component names, the Gauss-Seidel order, what a run
records by default, the system a run reads by default and the sweep's names of the car's
parameters.

One reason to change: what the paper's car is made of (its components and their names).
Every module of the car, the runs above it and their tools read these names from here.
"""
from __future__ import annotations

from pathlib import Path

#: The corners, in the order of every per-corner quantity: front left, front right, rear
#: left, rear right.
CORNERS = ("FL", "FR", "RL", "RR")
DAMPERS = tuple(f"damper_{c}" for c in CORNERS)
#: The car's components, as the SSP system names them.
COMPONENTS = ("vehicle",) + DAMPERS + ("controller",)
#: The system's inputs a road feeds, one per corner.
TRACK_COLUMNS = tuple(f"road_{c}" for c in CORNERS)
DEFAULT_SYSTEM = Path("fmus") / "FullVehicle.ssp"
#: Gauss-Seidel order: the plant steps on the damper forces of t_k, the controller samples
#: the plant at t_{k+1}, the dampers give the forces of t_{k+1} (see cosim.engine.algorithm).
DEFAULT_ORDER = ("vehicle", "controller") + DAMPERS
#: What the paper's evaluation needs, recorded by default.
DEFAULT_RECORD = (
    TRACK_COLUMNS
    + tuple(f"vehicle.{n}" for n in ("z_g", "theta", "phi", "a_g", "alpha_theta", "alpha_phi"))
    + tuple(f"vehicle.{k}_{c}" for k in ("defl", "defl_rate", "tyre_load_dyn") for c in CORNERS)
    + tuple(f"damper_{c}.{k}" for k in ("F", "I_eff") for c in CORNERS)
    + tuple(f"controller.I_cmd_{c}" for c in CORNERS)
)

#: Convenience names of a sweep (``mr-cosim sweep --set alpha=...``) -> the
#: ``component.variable`` parameters they set.
SWEEP_ALIASES = {
    "alpha": ("controller.alpha",),
    "strategy": ("controller.strategy",),
    "i_max": ("controller.i_max",) + tuple(f"damper_{c}.i_max" for c in CORNERS),
}
#: The aliases that are only another name for one parameter: a sweep's spec uses the long
#: name.
SWEEP_RENAME = {"alpha": "controller.alpha", "strategy": "controller.strategy"}
