"""The analytic engine: fixed-step RK4 of the closed loop (Eq. 26-28), compiled with numba.

The controller is evaluated at every RK4 stage (a continuous-time controller, as in the
paper's analysis) or, with ``Scenario.sample_rate``, held between samples (zero-order hold).
Friction is Eq. 27 (``callback``) or its Karnopp exact-stick variant (``karnopp``). The
kernel (:mod:`smc_mujoco.sim.ode_kernel`) runs a batch of plants, each with its own parameters, gains
and initial state, in blocks of plants that share a law, the plants the inner loop of every stage, the
blocks in parallel (``prange``); a batch of one block runs without threads. It records every
``stride``-th step and keeps exact per-step statistics. A plant's bits do not depend on its batch.

The step loop runs in chunks of :data:`CHUNK` steps so that the reference table stays small,
Ctrl-C is honoured between chunks and a divergence stops the run at once.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.servo.control import sampled_control
from smc_mujoco.servo.names import ODE_FRICTION_MODES
from smc_mujoco.servo.reference import reference, reference_table
from smc_mujoco.servo.references import PaperReference, Reference
from smc_mujoco.servo.scenario import Scenario, shared_reference
from smc_mujoco.sim.batch import accumulate_rows, prepare
from smc_mujoco.sim.ode_kernel import MODE_CALLBACK, MODE_KARNOPP, block, block_one, blocks_of, friction_at, rk4_chunk
from smc_mujoco.sim.trajectory import Trajectory

CHUNK = 1 << 16


@njit(cache=True, error_model="numpy")
def _chunk_serial(state, stats, fail, fail_state, P, G, bands, blocks, ref, n0, n1, h, stride, zoh, tail_step, mode,
                  rec):  # fmt: skip
    """:func:`rk4_chunk` without threads, for a batch of one block (a threaded kernel keeps a thread spinning)."""
    if blocks[0, 1] - blocks[0, 0] == 1:
        block_one(state, stats, fail, fail_state, P, G, bands, blocks[0, 0], blocks[0, 2], ref, n0, n1, h, stride, zoh,
                  tail_step, mode, rec)  # fmt: skip
        return
    for b in range(blocks.shape[0]):
        block(state, stats, fail, fail_state, P, G, bands, blocks[b, 0], blocks[b, 1], blocks[b, 2], ref, n0, n1, h,
              stride, zoh, tail_step, mode, rec)  # fmt: skip


class ReferenceChunks:
    """A batch's reference, chunk by chunk on the RK4 half-step grid ``(2 n0 + j) h / 2``, and its (x_d, v_d) at the
    recorded steps, read off the same tables (``(2 n) (h / 2)`` is ``n h`` exactly). Both ODE kernels, the
    sliding-mode batch and the PID baseline, step through it.

    Args:
        signal: the reference (Eq. 29 goes through its compiled table, as it always has).
        h: the step, s.
        n_steps: the steps of the run.
        stride: record every ``stride``-th step.
        n_rec: the recorded samples (``n_steps // stride + 1``).

    Attributes:
        start: ``(x_d(0), v_d(0))``.
        recorded: (n_rec, 2) ``(x_d, v_d)`` at the recorded steps, filled as the chunks are taken.
    """

    def __init__(self, signal: Reference, h: float, n_steps: int, stride: int, n_rec: int) -> None:
        paper = isinstance(signal, PaperReference)
        if not paper:
            signal.covers(n_steps * h)
        self.signal = None if paper else signal
        self.start = (reference(0.0)[:2]) if paper else tuple(float(v) for v in signal.evaluate(0.0)[:2])
        self.h, self.n_steps, self.stride = h, n_steps, stride
        self.recorded = np.empty((n_rec, 2))
        self.recorded[0] = self.start
        self._table = np.empty((2 * CHUNK + 1, 2))

    def __iter__(self) -> Iterator[tuple[int, int, NDArray[np.float64]]]:
        """``(n0, n1, table)`` per chunk: steps n0..n1 and their (2 (n1 - n0) + 1, 2) table (one buffer, reused)."""
        h, st, ref = self.h, self.stride, self._table
        for n0 in range(0, self.n_steps, CHUNK):
            n1 = min(n0 + CHUNK, self.n_steps)
            if self.signal is None:
                reference_table(2 * n0, 2 * (n1 - n0) + 1, 0.5 * h, ref)
            else:
                ref[: 2 * (n1 - n0) + 1] = self.signal.table(n0, n1 - n0, h)
            recorded = np.arange((n0 // st + 1) * st, n1 + 1, st)
            self.recorded[recorded // st] = ref[2 * (recorded - n0)]
            yield n0, n1, ref

    def columns(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(x_d, v_d)`` at the recorded steps, as a trajectory takes them."""
        return self.recorded[:, 0], self.recorded[:, 1]


def simulate(
    scenarios: Scenario | Sequence[Scenario],
    *,
    friction: str = "callback",
    dt: float | None = None,
    duration: float | None = None,
    stride: int = 1,
    tail_from: float = 1.0,
    stick_band: float | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Simulate a batch of closed loops with fixed-step RK4.

    Args:
        scenarios: one scenario or a batch (leading axis of the result, in this order).
        friction: ``"callback"`` (Eq. 27, sgn(0) = 0) or ``"karnopp"`` (exact stick).
        dt: step, s; None for the rule of :mod:`smc_mujoco.sim.timestep`.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step (statistics still use every step).
        tail_from: start of the tail window of the ``tail_*`` statistics, s.
        stick_band: Karnopp band half-width, rad/s; None: each plant's own
            (:func:`smc_mujoco.sim.timestep.stick_band`), wide enough that one step cannot jump it.
        progress: called with the fraction done after each chunk.

    Returns:
        a :class:`Trajectory` with ``n_steps // stride + 1`` samples per plant.

    Raises:
        UsageError: bad options or a step that breaks the RK4 bound (see :func:`choose_dt`).
        SimulationError: a state that stopped being finite, with the plant, time and state.
    """
    b = prepare(
        scenarios, friction=friction, modes=ODE_FRICTION_MODES, dt=dt, duration=duration, stride=stride,
        tail_from=tail_from, stick_band=stick_band,
    )  # fmt: skip
    N, h, n_steps, P, laws, G, band = b.n_plants, b.dt, b.n_steps, b.P, b.laws, b.G, b.band
    mode = MODE_KARNOPP if friction == "karnopp" else MODE_CALLBACK
    x0, v0 = b.x0.copy(), b.v0.copy()
    rec = np.empty((4, N, b.n_rec))
    # the initial state is sample 0 and enters the statistics
    chunks = ReferenceChunks(shared_reference(b.scenarios), h, n_steps, b.stride, b.n_rec)
    xd0, vd0 = chunks.start
    e1, e2 = x0 - xd0, v0 - vd0
    s = e2 + G[:, 2] * e1
    u0 = np.array([sampled_control(s[i], e2[i], laws[i], *G[i, :2], *G[i, 2:]) for i in range(N)])
    F0 = np.array([friction_at(mode, v0[i], u0[i] - P[i, 5], *P[i, 1:5], band[i]) for i in range(N)])
    rec[:, :, 0] = (x0, v0, u0, F0)
    stats = b.new_stats()
    ulast = u0.copy()
    accumulate_rows(stats, ulast, e1[None], e2[None], s[None], u0[None], 0, b.tail_step)
    # x, v, the held control, the last control and the friction at the state, carried across chunks
    state = np.stack([x0, v0, u0, ulast, F0])
    fail, fail_state = np.full(N, -1, dtype=np.int64), np.empty((N, 2))
    blocks = blocks_of(laws)
    kernel = rk4_chunk if len(blocks) > 1 else _chunk_serial  # one block: no threads to start
    t_start = time.perf_counter()
    for n0, n1, ref in chunks:
        kernel(state, stats, fail, fail_state, P, G, band, blocks, ref, n0, n1, h, b.stride, b.zoh, b.tail_step, mode,
               rec)  # fmt: skip
        if (fail >= 0).any():
            i = int(np.flatnonzero(fail >= 0)[0])
            raise b.diverged(i, int(fail[i]), float(fail_state[i, 0]), float(fail_state[i, 1]), last_finite=False)
        if progress is not None:
            progress(n1 / n_steps)
    wall = time.perf_counter() - t_start
    return b.trajectory(list(rec), stats, engine="ode", wall_s=wall, reference=chunks.columns())
