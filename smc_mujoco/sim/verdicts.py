"""Verdicts of a simulated trajectory against the paper's sets: when a plant left a set, and how it relates to it.

A verdict needs both a set (:mod:`smc_mujoco.theory.sets`) and a run (:class:`~smc_mujoco.sim.trajectory.Trajectory`),
so it lives here, above the theory, which never sees a trajectory. Every verdict is taken on the set's closure with
the relative tolerance :data:`~smc_mujoco.theory.sets.EXIT_TOL` (the conventions of :mod:`smc_mujoco.theory.sets`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, sets_for


def first_exit(st: ErrorSet, traj: Trajectory, *, tol: float = EXIT_TOL) -> NDArray[np.float64]:
    """First recorded time at which each plant of ``traj`` is outside ``st``'s closure (margin < -tol), s; NaN if never.

    A start on a face (margin 0) is not an exit. Between recorded samples nothing is seen: with
    ``stride > 1`` use :meth:`~smc_mujoco.theory.sets.ErrorSet.stats_margin` for the exact verdict over every step.

    Args:
        st: the set.
        traj: the simulated batch.
        tol: margin below which a sample counts as outside the closure (normalised margin, see
            :meth:`~smc_mujoco.theory.sets.ErrorSet.margin`).

    Returns:
        (N,) times.
    """
    out_ = st.margin(traj.e1, traj.e2) < -tol
    first = np.argmax(out_, axis=1)
    t = traj.t[first].astype(np.float64)
    t[~out_.any(axis=1)] = np.nan
    return t


def set_verdict(traj: Trajectory, st: ErrorSet, i: int = 0, *, tol: float = EXIT_TOL) -> dict[str, object]:
    """How plant ``i`` of ``traj`` relates to one set.

    Args:
        traj: the simulated batch.
        st: the set.
        i: the plant's row in ``traj``.
        tol: margin below which a sample counts as outside the closure (rad or rad/s, normalised margin).

    Returns:
        a dict with the keys below.

    Keys:
        inside: stayed in the closure at every integration step (exact, from the per-step stats, when
            the set is bounded or a strip: both are boxes in (e1, s)); bool.
        min_margin: smallest margin over every step (exact, same source); < 0 means it left.
        first_exit: first recorded time outside the closure, s (None: never, or only between samples).
        worst_face: the face of the smallest recorded margin ("e1", "s_hi", "s_lo").
        start_margin, starts_on_boundary: the margin at t = 0 and whether |start_margin| <= tol.
        strict_after_start: the printed (strict) set holds at every recorded sample with t > 0.
        first_entry: first recorded time in the closure, s (None: never).
        stays_after_entry: no recorded sample outside the closure after first_entry.
        min_margin_after_entry: smallest recorded margin from first_entry on.
    """
    e1, e2 = traj.e1[i], traj.e2[i]
    faces = st.face_margins(e1, e2)
    m = np.minimum.reduce(list(faces.values()))
    exact = float(st.stats_margin({k: v[i : i + 1] for k, v in traj.stats.items()})[0])
    outside = m < -tol
    exit_t = float(traj.t[np.argmax(outside)]) if outside.any() else None
    k_worst = int(np.argmin(m))
    worst_face = min(faces, key=lambda f: faces[f][k_worst])
    inside_rec = ~outside
    if inside_rec.any():
        j = int(np.argmax(inside_rec))
        first_entry = float(traj.t[j])
        stays = bool(inside_rec[j:].all())
        after = float(m[j:].min())
    else:
        first_entry, stays, after = None, False, None
    strict = bool(st.contains(e1[1:], e2[1:]).all()) if e1.size > 1 else True
    return {
        "label": st.label,
        "inside": bool(exact >= -tol),
        "min_margin": exact,
        "first_exit": exit_t,
        "worst_face": worst_face,
        "start_margin": float(m[0]),
        "starts_on_boundary": bool(abs(m[0]) <= tol),
        "strict_after_start": strict,
        "first_entry": first_entry,
        "stays_after_entry": stays,
        "min_margin_after_entry": after,
    }


def set_fields(traj: Trajectory, scenario: Scenario, i: int = 0) -> dict[str, object]:
    """Per-set verdicts of plant ``i`` for ``simulate --json``: ``{"sets": {name: set_verdict(...)}}``.

    Args:
        traj: the simulated batch.
        scenario: the closed loop of plant ``i``; its sets are :func:`~smc_mujoco.theory.sets.sets_for` it.
        i: the plant's row in ``traj``.
    """
    return {"sets": {st.name: set_verdict(traj, st, i) for st in sets_for(scenario)}}
