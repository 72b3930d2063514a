"""The energy the MR damper dissipates per cycle of harmonic excitation (tooling), from the
loops of the paper's Fig. 3.

The loops themselves (``x(t) = A sin(2 pi f t)``, constant current) are sampled, drawn and
written by `cosim.figures.damper_loops` (the figure's data, which ``mr-cosim compare``'s
figures draw as well); ``mr-cosim damper-loops`` is `cosim.cli.damper_loops`.
"""
from __future__ import annotations

import numpy as np

from damper_fmu import physics

from cosim.figures.damper_loops import harmonic_loop


def dissipated_energy(params: physics.DamperParams, current: float, amplitude: float = 0.004,
                      frequency: float = 4.0, samples: int = 20001) -> float:
    """Energy dissipated per cycle, the loop area ``oint F dx = int F v dt`` [J]."""
    t, _, v, force = harmonic_loop(params, current, amplitude, frequency, samples)
    power = force * v
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))  # trapezoid rule
