"""Identify the MR damper coefficients the paper does not give (tooling; not run in an FMU).

Method
------
1. The suspension velocities "met on the class D road at 40 km/h": the RMS deflection
   rate of the *passive* car (c_s = 1800 N*s/m), from a covariance analysis of the linear
   7-DOF plant driven by the road model of eq. (10): the augmented system
   ``[plant; four road filters]`` gives the stationary covariance ``P`` from the Lyapunov
   equation ``A P + P A^T + B W B^T = 0`` (white noise of unit one-sided spectral density,
   so ``W = 1/2``). The four tracks are taken as independent here (the rear-axle delay
   correlates front and rear; it changes the RMS deflection rate by a few percent, and a
   covariance analysis cannot carry a pure delay). Result: 0.411 m/s, pooled over the
   four corners.
2. The damper's equivalent viscous damping at that velocity RMS,
   ``c_eq(I) = E[F v] / E[v^2]`` (statistical linearisation), must be the paper's optimal
   range: 1200 N*s/m at 0 A and 2700 N*s/m at 1 A (Sec. II.C).
3. ``c_eq`` is linear in alpha and c, so with beta, delta and the tanh term's share of
   ``c_eq`` chosen (30 % at 0 A, 65 % at 1 A) the coefficients follow in closed form:
   ``damper_fmu.physics.identify``.

``mr-cosim identify-damper`` (`cosim.cli.identify_damper`) prints `identification`.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from cosim.car.road_spectra import DEFAULT_N1, ISO8608_G0, ISO8608_N0
from damper_fmu import physics as damper
from vehicle_fmu import physics as vehicle


def stationary_covariance(params: vehicle.VehicleParams = vehicle.VehicleParams(),
                          road_class: str = "D", speed_kmh: float = 40.0,
                          n1: float = DEFAULT_N1) -> dict:
    """Stationary RMS of every plant output on a random road, four independent tracks.

    Returns ``{output name: RMS}`` in the output's unit. A second, independent code path
    to the time-domain co-simulation for a linear (passive) car.
    """
    A, B = vehicle.state_space(params)
    Cy, Dy = vehicle.output_matrices(params)
    v = speed_kmh / 3.6
    a = 2 * np.pi * n1 * v  # eq. (10): q' = -a q + b w
    b = 2 * np.pi * ISO8608_N0 * np.sqrt(ISO8608_G0[road_class] * v)
    n = A.shape[0]
    Aa = np.zeros((n + 4, n + 4))
    Aa[:n, :n] = A
    Aa[:n, n:] = B[:, :4]
    Aa[n:, n:] = -a * np.eye(4)
    Ba = np.zeros((n + 4, 4))
    Ba[n:] = b * np.eye(4)
    P = scipy.linalg.solve_continuous_lyapunov(Aa, -0.5 * Ba @ Ba.T)
    C = np.hstack([Cy, Dy[:, :4]])
    rms = np.sqrt(np.diag(C @ P @ C.T))
    return dict(zip(vehicle.OUTPUT_NAMES, rms.tolist()))


def suspension_velocity_rms(**kwargs) -> float:
    """Pooled RMS deflection rate over the four corners of the passive car [m/s]."""
    rms = stationary_covariance(**kwargs)
    rates = np.array([rms[f"defl_rate_{c}"] for c in vehicle.CORNERS])
    return float(np.sqrt(np.mean(rates ** 2)))


def identify_default() -> tuple:
    """``(sigma_v [m/s], DamperParams)`` by the method of the module docstring."""
    sigma_v = suspension_velocity_rms()
    return sigma_v, damper.identify(sigma_v)


def identification() -> dict:
    """What ``mr-cosim identify-damper`` reports: the passive car's RMS suspension velocity
    [m/s], the identified coefficients, and the equivalent damping [N*s/m] of the shipped
    defaults at 0 to 1 A."""
    sigma_v, identified = identify_default()
    shipped = damper.DamperParams()
    ceq = {f"{i:.2f}": damper.equivalent_damping(shipped, i, sigma_v)
           for i in (0.0, 0.25, 0.5, 0.75, 1.0)}
    return {
        "suspension_velocity_rms_m_per_s": sigma_v,
        "identified": {k: getattr(identified, k) for k in ("alpha_0", "alpha_1", "c_0", "c_1",
                                                           "beta", "delta")},
        "shipped_equivalent_damping_N_s_per_m": ceq,
    }


def identification_text(result: dict) -> str:
    """`identification`'s ``result`` as ``mr-cosim identify-damper`` prints it."""
    sigma_v = result["suspension_velocity_rms_m_per_s"]
    ceq = result["shipped_equivalent_damping_N_s_per_m"]
    return "\n".join([
        f"RMS suspension velocity, passive car, ISO 8608 class D, 40 km/h: {sigma_v:.4f} m/s",
        "identified coefficients: " + ", ".join(
            f"{k} = {v:.6g}" for k, v in result["identified"].items()),
        "equivalent viscous damping of the shipped defaults [N*s/m]: " + ", ".join(
            f"{k} A: {v:.0f}" for k, v in ceq.items())])
