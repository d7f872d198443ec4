"""The analytic engine's step kernel: RK4 of a batch of closed loops, plants as the inner loop.

A batch is cut into blocks of at most :data:`BLOCK` plants that share a control law; each thread takes a
block and keeps its plants' state and parameters in contiguous arrays (structure of arrays). Every RK4 stage
is a few loops over the block's plants (the switching values, the law, the friction, the accelerations),
each loop body branch-free arithmetic: the law's ``atan``/``tanh`` and the Stribeck weight's ``exp`` are
:mod:`smc_mujoco.servo.elementary`'s, so LLVM compiles the loops to SIMD instructions. Every plant still does
the arithmetic of a plant alone, in the same order, so its bits do not depend on its block, the batch's size
or the thread count (a vector lane and the scalar remainder run the same IEEE operations; nothing is fused or
reordered but the written ``fma``).

The per-step statistics are :func:`smc_mujoco.sim.batch.accumulate`'s reductions, done here on the block's
arrays (:func:`_accumulate_block`). A plant whose state stops being finite, or whose |v| passes
:data:`~smc_mujoco.sim.batch.V_LIMIT`, is recorded in ``fail`` with its state at that step; the caller raises.
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import njit, prange

from smc_mujoco.servo.control import law_torque, sampled_control
from smc_mujoco.servo.elementary import larger, smaller
from smc_mujoco.servo.friction import karnopp, stribeck_scalar
from smc_mujoco.sim.batch import (
    MAX_ABS_E1,
    MAX_ABS_E2,
    MAX_ABS_S,
    MAX_ABS_U,
    MAX_S,
    MIN_S,
    N_STATS,
    TAIL_E1,
    TAIL_E2,
    TAIL_S,
    TAIL_U,
    TV_U,
    V_LIMIT,
)  # fmt: skip

#: Plants a thread steps together (the block's arrays stay in the first-level cache).
BLOCK = 64
MODE_CALLBACK, MODE_KARNOPP = 0, 1


@njit(cache=True, inline="always")
def friction_at(mode, v, applied, Fs, Fc, vs, sigma, band):
    """The friction torque of ``mode`` (:data:`MODE_CALLBACK`: Eq. 27; :data:`MODE_KARNOPP`: exact stick), N m.

    Args:
        mode: the friction mode id.
        v: joint velocity, rad/s.
        applied: every other torque on the joint (u - T_L), N m.
        Fs, Fc, vs, sigma: the Stribeck parameters (:func:`smc_mujoco.servo.friction.stribeck`).
        band: Karnopp band half-width, rad/s.
    """
    if mode == MODE_KARNOPP:
        return karnopp(v, applied, Fs, Fc, vs, sigma, band)
    return stribeck_scalar(v, Fs, Fc, vs, sigma)


def blocks_of(laws: np.ndarray, size: int = BLOCK) -> np.ndarray:
    """Cut a batch into blocks of consecutive plants with one law each: (n_blocks, 3) int64 [start, stop, law].

    Args:
        laws: (N,) each plant's law id.
        size: the most plants in a block.
    """
    out: list[tuple[int, int, int]] = []
    start = 0
    for i in range(1, len(laws) + 1):
        if i == len(laws) or laws[i] != laws[start] or i - start == size:
            out.append((start, i, int(laws[start])))
            start = i
    return np.array(out, dtype=np.int64).reshape(-1, 3)


@njit(cache=True, parallel=True, error_model="numpy")
def rk4_chunk(
    state, stats, fail, fail_state, P, G, bands, blocks, ref, n0, n1, h, stride, zoh, tail_step, mode, rec,
):  # fmt: skip
    """Advance every plant from step n0 to n1 (global step indices).

    Args:
        state: (5, N) each plant's x, v, held control, last control and the friction at its state (stage 1
            of the next step), carried from one chunk to the next; updated in place.
        stats: (N, N_STATS) statistics, updated in place.
        fail: (N,) int64: -1 while healthy, else the step at which the state stopped being finite or |v|
            passed V_LIMIT; fail_state: (N, 2) the (x, v) at that step.
        P: (N, 6) [J, Fs, Fc, vs, sigma, TL]; G: (N, 6) [k, gamma, lam, u_max, Ts_implicit, J_n] (the control
            at a sample is :func:`sampled_control`: the law, or its implicit form); bands: (N,) Karnopp band
            half-widths (unused in callback mode).
        blocks: (n_blocks, 3) [start, stop, law] from :func:`blocks_of`.
        ref: (2 (n1 - n0) + 1, 2) the reference (x_d, v_d) on the half-step grid from t = n0 h.
        n0, n1: the chunk's first and last step; h: the step, s; stride: record every stride-th step;
        zoh: steps per controller sample (0: continuous); tail_step: the first step of the tail window;
        mode: MODE_CALLBACK (Eq. 27) or MODE_KARNOPP.
        rec: (4, N, n_rec) x, v, u, F written at the steps that are multiples of ``stride``.
    """
    for b in prange(blocks.shape[0]):
        block(state, stats, fail, fail_state, P, G, bands, blocks[b, 0], blocks[b, 1], blocks[b, 2], ref, n0, n1,
               h, stride, zoh, tail_step, mode, rec)  # fmt: skip


@njit(cache=True, error_model="numpy")
def block(state, stats, fail, fail_state, P, G, bands, i0, i1, law, ref, n0, n1, h, stride, zoh, tail_step, mode,
          rec):  # fmt: skip
    """Advance the plants ``i0 .. i1 - 1``, which share the law ``law``, as :func:`rk4_chunk` does (its arguments)."""
    m = i1 - i0
    half = 0.5 * h
    sixth = h / 6.0
    B = BLOCK
    # the block's parameters, contiguous
    J, Fs, Fc, vsb, sig, TL = np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    k, gam, lam, umax, band = np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    # state and the stages
    x, v, uh, up, uc, fr = np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    a1, a2, a3, a4 = np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    xa, va, u, s = np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    x2, v2, x3, v3 = np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    xn, vn, e1, e2 = np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    st = np.empty((N_STATS, B))
    alive = np.zeros(B, dtype=np.bool_)
    n_alive = 0
    for q in range(m):
        i = i0 + q
        J[q], Fs[q], Fc[q], vsb[q], sig[q], TL[q] = P[i, 0], P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
        k[q], gam[q], lam[q], umax[q], band[q] = G[i, 0], G[i, 1], G[i, 2], G[i, 3], bands[i]
        x[q], v[q], uh[q], up[q], fr[q] = state[0, i], state[1, i], state[2, i], state[3, i], state[4, i]
        for j in range(N_STATS):
            st[j, q] = stats[i, j]
        if fail[i] < 0:
            alive[q] = True
            n_alive += 1
        # the control at the current state, carried from the end of one step to stage 1 of the next
        e2q = v[q] - ref[0, 1]
        uc[q] = sampled_control(e2q + lam[q] * (x[q] - ref[0, 0]), e2q, law, k[q], gam[q], lam[q], umax[q], G[i, 4],
                                G[i, 5])  # fmt: skip
    for n in range(n0, n1):
        if n_alive == 0:
            break
        j = 2 * (n - n0)
        xd1, vd1, xd2, vd2 = ref[j + 1, 0], ref[j + 1, 1], ref[j + 2, 0], ref[j + 2, 1]
        resample = zoh == 0 or (n + 1) % zoh == 0  # the next state's u is the law's, not the held one
        # stage 1 (t_n): the friction at the state was computed at the end of the step before
        if zoh > 0:
            if n % zoh == 0:  # a sampled controller samples at this step
                for q in range(m):
                    uh[q] = uc[q]
            for q in range(m):
                u[q] = uh[q]
        else:
            for q in range(m):
                u[q] = uc[q]
        for q in range(m):
            a1[q] = (u[q] - fr[q] - TL[q]) / J[q]
            x2[q] = x[q] + half * v[q]
            v2[q] = v[q] + half * a1[q]
        # stage 2 (t_n + h/2)
        if zoh == 0:
            for q in range(m):
                u[q] = law_torque((v2[q] - vd1) + lam[q] * (x2[q] - xd1), law, k[q], gam[q], umax[q])
        if mode == MODE_KARNOPP:
            for q in range(m):
                a2[q] = (u[q] - karnopp(v2[q], u[q] - TL[q], Fs[q], Fc[q], vsb[q], sig[q], band[q]) - TL[q]) / J[q]
        else:
            for q in range(m):
                a2[q] = (u[q] - stribeck_scalar(v2[q], Fs[q], Fc[q], vsb[q], sig[q]) - TL[q]) / J[q]
        for q in range(m):
            x3[q] = x[q] + half * v2[q]
            v3[q] = v[q] + half * a2[q]
        # stage 3 (t_n + h/2)
        if zoh == 0:
            for q in range(m):
                u[q] = law_torque((v3[q] - vd1) + lam[q] * (x3[q] - xd1), law, k[q], gam[q], umax[q])
        if mode == MODE_KARNOPP:
            for q in range(m):
                a3[q] = (u[q] - karnopp(v3[q], u[q] - TL[q], Fs[q], Fc[q], vsb[q], sig[q], band[q]) - TL[q]) / J[q]
        else:
            for q in range(m):
                a3[q] = (u[q] - stribeck_scalar(v3[q], Fs[q], Fc[q], vsb[q], sig[q]) - TL[q]) / J[q]
        # stage 4 (t_n + h)
        for q in range(m):
            xa[q] = x[q] + h * v3[q]
            va[q] = v[q] + h * a3[q]
        if zoh == 0:
            for q in range(m):
                u[q] = law_torque((va[q] - vd2) + lam[q] * (xa[q] - xd2), law, k[q], gam[q], umax[q])
        if mode == MODE_KARNOPP:
            for q in range(m):
                a4[q] = (u[q] - karnopp(va[q], u[q] - TL[q], Fs[q], Fc[q], vsb[q], sig[q], band[q]) - TL[q]) / J[q]
        else:
            for q in range(m):
                a4[q] = (u[q] - stribeck_scalar(va[q], Fs[q], Fc[q], vsb[q], sig[q]) - TL[q]) / J[q]
        # the update
        bad = 0  # a failed plant's state is garbage from then on: the caller raises, the scan below skips it
        for q in range(m):
            xq = x[q] + sixth * (v[q] + 2.0 * v2[q] + 2.0 * v3[q] + va[q])
            vq = v[q] + sixth * (a1[q] + 2.0 * a2[q] + 2.0 * a3[q] + a4[q])
            xn[q] = xq
            vn[q] = vq
            bad += 1 - np.int64(math.isfinite(xq) & math.isfinite(vq) & (abs(vq) < V_LIMIT))
        if bad > 0:
            for q in range(m):
                ok = math.isfinite(xn[q]) and math.isfinite(vn[q]) and abs(vn[q]) < V_LIMIT
                if alive[q] and not ok:
                    fail[i0 + q] = n + 1
                    fail_state[i0 + q, 0], fail_state[i0 + q, 1] = xn[q], vn[q]
                    alive[q] = False
                    n_alive -= 1
        # the new state at t_{n+1}: its control, the statistics, the recording and stage 1's friction of the next step
        for q in range(m):
            x[q] = xn[q]
            v[q] = vn[q]
            e1[q] = xn[q] - xd2
            e2[q] = vn[q] - vd2
            s[q] = e2[q] + lam[q] * e1[q]
        if zoh == 0:
            for q in range(m):
                uc[q] = law_torque(s[q], law, k[q], gam[q], umax[q])
                u[q] = uc[q]
        elif resample:
            for q in range(m):
                uc[q] = sampled_control(s[q], e2[q], law, k[q], gam[q], lam[q], umax[q], G[i0 + q, 4], G[i0 + q, 5])
                u[q] = uc[q]
        else:
            for q in range(m):
                u[q] = uh[q]
        for q in range(m):
            a_1, a_2, a_s, a_u = abs(e1[q]), abs(e2[q]), abs(s[q]), abs(u[q])
            st[MAX_ABS_E1, q] = larger(st[MAX_ABS_E1, q], a_1)
            st[MAX_ABS_E2, q] = larger(st[MAX_ABS_E2, q], a_2)
            st[MAX_ABS_S, q] = larger(st[MAX_ABS_S, q], a_s)
            st[MAX_ABS_U, q] = larger(st[MAX_ABS_U, q], a_u)
            st[MIN_S, q] = smaller(st[MIN_S, q], s[q])
            st[MAX_S, q] = larger(st[MAX_S, q], s[q])
            st[TV_U, q] += abs(u[q] - up[q])
        if n + 1 >= tail_step:
            for q in range(m):
                st[TAIL_E1, q] = larger(st[TAIL_E1, q], abs(e1[q]))
                st[TAIL_E2, q] = larger(st[TAIL_E2, q], abs(e2[q]))
                st[TAIL_S, q] = larger(st[TAIL_S, q], abs(s[q]))
                st[TAIL_U, q] = larger(st[TAIL_U, q], abs(u[q]))
        # the control of stage 1 of the next step is this u (held or not), so is its friction
        if mode == MODE_KARNOPP:
            for q in range(m):
                fr[q] = karnopp(vn[q], u[q] - TL[q], Fs[q], Fc[q], vsb[q], sig[q], band[q])
        else:
            for q in range(m):
                fr[q] = stribeck_scalar(vn[q], Fs[q], Fc[q], vsb[q], sig[q])
        for q in range(m):
            up[q] = u[q]
        if (n + 1) % stride == 0:
            r = (n + 1) // stride
            if r < rec.shape[2]:
                for q in range(m):
                    rec[0, i0 + q, r], rec[1, i0 + q, r] = x[q], v[q]
                    rec[2, i0 + q, r], rec[3, i0 + q, r] = u[q], fr[q]
    for q in range(m):
        i = i0 + q
        if alive[q]:
            state[0, i], state[1, i], state[2, i], state[3, i], state[4, i] = x[q], v[q], uh[q], up[q], fr[q]
            for j in range(N_STATS):
                stats[i, j] = st[j, q]


def _called(fn, name: str):
    """``fn`` compiled as a function that is called, not inlined (numba inlines ``inline="always"`` functions into
    each call site, and type-infers each copy anew: a scalar kernel that vectorises nothing compiles faster with
    one called copy). Its own name keeps numba's cache from mixing it with ``fn``'s builds."""
    copy = types.FunctionType(fn.py_func.__code__, fn.py_func.__globals__, name, fn.py_func.__defaults__,
                              fn.py_func.__closure__)  # fmt: skip
    copy.__qualname__ = name
    return njit(cache=True)(copy)


_law = _called(law_torque, "law_torque_called")


@njit(cache=True)
def _accel(mode, u, v, TL, J, Fs, Fc, vs, sig, band):
    """``(u - F - TL) / J``, F the friction of ``mode`` at ``v`` under ``u`` (Eq. 26), as :func:`block` computes it."""
    if mode == MODE_KARNOPP:
        return (u - karnopp(v, u - TL, Fs, Fc, vs, sig, band) - TL) / J
    return (u - stribeck_scalar(v, Fs, Fc, vs, sig) - TL) / J


@njit(cache=True, error_model="numpy")
def block_one(state, stats, fail, fail_state, P, G, bands, i, law, ref, n0, n1, h, stride, zoh, tail_step, mode, rec):
    """:func:`block` for the single plant ``i`` in scalars (the same operations in the same order: the same bits,
    ``tests/test_ode.py``): a block of one plant pays for every loop and keeps its values in arrays."""
    half, sixth = 0.5 * h, h / 6.0
    J, Fs, Fc, vsb, sig, TL = P[i, 0], P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
    k, gam, lam, umax, band, Tsi, Jn = G[i, 0], G[i, 1], G[i, 2], G[i, 3], bands[i], G[i, 4], G[i, 5]
    x, v, uh, up, fr = state[0, i], state[1, i], state[2, i], state[3, i], state[4, i]
    st = stats[i].copy()
    if fail[i] >= 0:
        return
    e2q = v - ref[0, 1]
    uc = sampled_control(e2q + lam * (x - ref[0, 0]), e2q, law, k, gam, lam, umax, Tsi, Jn)
    for n in range(n0, n1):
        j = 2 * (n - n0)
        xd1, vd1, xd2, vd2 = ref[j + 1, 0], ref[j + 1, 1], ref[j + 2, 0], ref[j + 2, 1]
        if zoh > 0:
            if n % zoh == 0:
                uh = uc
            u = uh
        else:
            u = uc
        a1 = (u - fr - TL) / J
        x2 = x + half * v
        v2 = v + half * a1
        if zoh == 0:
            u = _law((v2 - vd1) + lam * (x2 - xd1), law, k, gam, umax)
        a2 = _accel(mode, u, v2, TL, J, Fs, Fc, vsb, sig, band)
        x3 = x + half * v2
        v3 = v + half * a2
        if zoh == 0:
            u = _law((v3 - vd1) + lam * (x3 - xd1), law, k, gam, umax)
        a3 = _accel(mode, u, v3, TL, J, Fs, Fc, vsb, sig, band)
        xa = x + h * v3
        va = v + h * a3
        if zoh == 0:
            u = _law((va - vd2) + lam * (xa - xd2), law, k, gam, umax)
        a4 = _accel(mode, u, va, TL, J, Fs, Fc, vsb, sig, band)
        xq = x + sixth * (v + 2.0 * v2 + 2.0 * v3 + va)
        vq = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if not (math.isfinite(xq) and math.isfinite(vq) and abs(vq) < V_LIMIT):
            fail[i] = n + 1
            fail_state[i, 0], fail_state[i, 1] = xq, vq
            return
        x, v = xq, vq
        e1 = xq - xd2
        e2 = vq - vd2
        s = e2 + lam * e1
        if zoh == 0:
            uc = _law(s, law, k, gam, umax)
            u = uc
        elif (n + 1) % zoh == 0:  # the next state's u is the law's, not the held one
            uc = sampled_control(s, e2, law, k, gam, lam, umax, Tsi, Jn)
            u = uc
        else:
            u = uh
        st[MAX_ABS_E1] = larger(st[MAX_ABS_E1], abs(e1))
        st[MAX_ABS_E2] = larger(st[MAX_ABS_E2], abs(e2))
        st[MAX_ABS_S] = larger(st[MAX_ABS_S], abs(s))
        st[MAX_ABS_U] = larger(st[MAX_ABS_U], abs(u))
        st[MIN_S] = smaller(st[MIN_S], s)
        st[MAX_S] = larger(st[MAX_S], s)
        st[TV_U] += abs(u - up)
        if n + 1 >= tail_step:
            st[TAIL_E1] = larger(st[TAIL_E1], abs(e1))
            st[TAIL_E2] = larger(st[TAIL_E2], abs(e2))
            st[TAIL_S] = larger(st[TAIL_S], abs(s))
            st[TAIL_U] = larger(st[TAIL_U], abs(u))
        if mode == MODE_KARNOPP:
            fr = karnopp(vq, u - TL, Fs, Fc, vsb, sig, band)
        else:
            fr = stribeck_scalar(vq, Fs, Fc, vsb, sig)
        up = u
        if (n + 1) % stride == 0:
            r = (n + 1) // stride
            if r < rec.shape[2]:
                rec[0, i, r], rec[1, i, r], rec[2, i, r], rec[3, i, r] = x, v, u, fr
    state[0, i], state[1, i], state[2, i], state[3, i], state[4, i] = x, v, uh, up, fr
    stats[i] = st
