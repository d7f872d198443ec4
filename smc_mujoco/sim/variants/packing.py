"""A scenario under a plant variant as the variant kernels take it: the step, and the packed parameter arrays.

:func:`variant_dt` is the paper engine's step rule, shortened where the variant adds a faster mode
(:func:`fast_rate`); :func:`pack` fills the columns of :mod:`smc_mujoco.sim.variants.kernels` from the
scenario, the variant and the prepared batch. Both engines of a variant (:mod:`~smc_mujoco.sim.variants.ode`,
:mod:`~smc_mujoco.sim.variants.mujoco`) run from these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.batch import Batch
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.sim.variants import kernels as kn
from smc_mujoco.sim.variants.variant import Variant


@dataclass(frozen=True)
class Packed:
    """A scenario and a variant as the kernels take them.

    Attributes:
        p: (:data:`~smc_mujoco.sim.variants.kernels.N_PARAMS`,) plant parameters and gains (SI units).
        flags: (:data:`~smc_mujoco.sim.variants.kernels.N_FLAGS`,) int64 switches.
        sp: (:data:`~smc_mujoco.sim.variants.kernels.N_SENSOR`,) sensor parameters.
        noise: (n_samples + 1,) angle noise per controller sample, rad (zeros without noise).
        y0: (:data:`~smc_mujoco.sim.variants.kernels.N_STATE`,) initial state.
    """

    p: NDArray[np.float64]
    flags: NDArray[np.int64]
    sp: NDArray[np.float64]
    noise: NDArray[np.float64]
    y0: NDArray[np.float64]


def fast_rate(sc: Scenario, var: Variant) -> float:
    """The fastest mode the variant adds to the loop, 1/s (0: none): RK4 needs ``h`` well below its inverse.

    ``1 / tau_e`` for the motor lag; ``sqrt(K (1/J_m + 1/J_l)) + D (1/J_m + 1/J_l)`` for the shaft;
    for LuGre the bristle rate ``sigma0 V / min(Fs, Fc)`` at V = 2 rad/s, the bristle spring
    ``sqrt(sigma0 / J_l)`` and damping ``(sigma1 + sigma) / J_l``.
    """
    J_m, J_l = var.inertias(sc.plant.J)
    rates = [0.0]
    if var.tau_e > 0.0:
        rates.append(1.0 / var.tau_e)
    if not var.rigid:
        inv = 1.0 / J_m + 1.0 / J_l
        rates.append(math.sqrt(var.shaft_k * inv) + var.shaft_d * inv)
    if var.friction == "lugre":
        g_min = max(min(sc.plant.Fs, sc.plant.Fc), 1e-12)
        rates += [var.sigma0 * 2.0 / g_min, math.sqrt(var.sigma0 / J_l), (var.sigma1 + sc.plant.sigma) / J_l]
    return max(rates)


def variant_dt(sc: Scenario, var: Variant, dt: float | None, duration: float | None) -> float | None:
    """The step to ask :func:`~smc_mujoco.sim.batch.prepare` for: ``dt``, or the paper rule's step
    shortened to ``1 / fast_rate`` where the variant is faster (None: the paper rule as it is)."""
    if dt is not None:
        return dt
    L = fast_rate(sc, var)
    h, _ = choose_dt([sc], None, duration)
    return None if h * L <= 1.0 else 1.0 / L


def pack(sc: Scenario, var: Variant, b: Batch) -> Packed:
    """The kernels' arrays for ``sc`` under ``var`` on the prepared batch ``b`` (one plant).

    Raises:
        UsageError: sensor effects without a sampled controller.
    """
    pl = sc.plant
    J_m, J_l = var.inertias(pl.J)
    law = kn.STW if var.law == "super-twisting" else sc.law_id
    p = np.zeros(kn.N_PARAMS)
    p[[kn.P_JM, kn.P_JL, kn.P_N, kn.P_TAU, kn.P_K, kn.P_D, kn.P_MGL]] = (
        J_m, J_l, var.gear, var.tau_e, var.shaft_k, var.shaft_d, var.mgl,
    )  # fmt: skip
    p[[kn.P_FS, kn.P_FC, kn.P_VS, kn.P_SIG, kn.P_TL]] = pl.Fs, pl.Fc, pl.vs, pl.sigma, pl.TL
    p[[kn.P_S0, kn.P_S1, kn.P_k, kn.P_GAM, kn.P_LAM, kn.P_UMAX, kn.P_K1, kn.P_K2]] = (
        var.sigma0, var.sigma1, sc.k, sc.gamma, sc.lam, sc.u_max, var.k1, var.k2,
    )  # fmt: skip
    sampled = b.zoh > 0
    if var.sensed and not sampled:
        raise UsageError(
            f"{sc.name}: encoder, velocity estimate, noise and delay need a sampled controller; give sample_rate"
        )
    flags = np.array([var.rigid, var.collocated and not var.rigid, var.friction == "lugre", law, var.tau_e > 0.0,
                      sampled], dtype=np.int64)  # fmt: skip
    Ts = b.zoh * b.dt if sampled else 0.0
    alpha = Ts / (var.velocity_tau + Ts) if var.velocity == "filter" else 0.0
    q = 2.0 * math.pi / var.encoder_counts if var.encoder_counts > 0 else 0.0
    vel = {"exact": kn.VEL_EXACT, "difference": kn.VEL_DIFF, "filter": kn.VEL_FILTER}[var.velocity]
    sp = np.array([q, vel, alpha, Ts, var.delay], dtype=np.float64)
    if sc.discretization == "implicit":
        if law == kn.STW:
            raise UsageError(
                f"{sc.name}: discretization='implicit' has no form for the super-twisting law; allowed: sgn, sat "
                "(or discretization='explicit')"
            )
        p[[kn.P_TSI, kn.P_JN]] = Ts, sc.implicit_J
    n_samples = b.n_steps // b.zoh + 1 if sampled else 1
    noise = np.zeros(n_samples)
    if var.noise_std > 0.0:
        noise = var.noise_std * np.random.default_rng(var.seed).standard_normal(n_samples)
    y0 = np.zeros(kn.N_STATE)
    y0[kn.X_M], y0[kn.V_M], y0[kn.X_L], y0[kn.V_L] = b.x0[0], b.v0[0], b.x0[0], b.v0[0]
    return Packed(p=p, flags=flags, sp=sp, noise=noise, y0=y0)
