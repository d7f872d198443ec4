"""The figures of an identification (``smc-mujoco identify``): measured against simulated, and F(v) with its band.

* ``heldout_<log>.png`` for each held-out log of the fixed split: the measured position with every
  model's simulated one (ODE; MuJoCo dashed over it), the velocity (the servo's own estimate where the
  log has it, else the difference quotient of the positions) with the simulated ones, and each model's
  position error over time;
* ``friction.png``: each model's friction curve F(v) at rest-free steady sliding (Eq. 27 for the Stribeck
  forms and LuGre's steady state, the load-dependent levels at the median torque the gear train carried),
  the fixed split's fit as a line and the band of the folds' fits around it;
* ``errors.png``: each model's held-out MAE and RMS, the fixed split's and leave-one-trajectory-out's.

The colours are Okabe and Ito's (:mod:`smc_mujoco.outputs.style`): the measurement black, one hue a model.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smc_mujoco.files import ensure_dir
from smc_mujoco.outputs.figures import new_figure, save_png
from smc_mujoco.outputs.style import OKABE_ITO
from smc_mujoco.servo.friction import load_dependent, stribeck
from smc_mujoco.sim.bench.logs import MeasuredLog
from smc_mujoco.sim.bench.plant import BenchPlant
from smc_mujoco.studies.identify.study import IdentifyStudy

#: One colour per friction model.
MODEL_COLORS: dict[str, str] = {
    "coulomb": OKABE_ITO["orange"], "stribeck": OKABE_ITO["blue"], "load-stribeck": OKABE_ITO["bluish green"],
    "lugre": OKABE_ITO["vermillion"],
}  # fmt: skip
MEASURED = OKABE_ITO["black"]


def measured_velocity(log: MeasuredLog) -> np.ndarray:
    """The log's velocity: its own estimate, or the central difference quotient of the positions, rad/s."""
    if log.speed is not None:
        return log.speed
    return np.gradient(log.position, log.t)


def torque_off_spans(log: MeasuredLog) -> list[tuple[float, float]]:
    """The (start, end) times of each run of samples with torque disabled, s."""
    off = np.concatenate([[False], ~log.enable, [False]]).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(off) == 1), np.flatnonzero(np.diff(off) == -1) - 1
    return [(float(log.t[a]), float(log.t[b])) for a, b in zip(starts, ends, strict=True)]


def steady_friction(plant: BenchPlant, v: np.ndarray, transmitted: float) -> np.ndarray:
    """F(v) in steady sliding, N m: Eq. 27 with the model's levels (load-dependent ones at ``transmitted``)."""
    Fs, Fc = plant.levels
    if plant.model == "load-stribeck":
        Fs, Fc = load_dependent(Fs, Fc, plant.mu_s, plant.mu_c, transmitted)
    return np.asarray(stribeck(v, Fs, Fc, plant.vs, plant.sigma))


def _heldout_figure(study: IdentifyStudy, i: int, path: Path) -> Path:
    log = study.logs[i]
    fig = new_figure((11.0, 8.0))
    a, b, c = fig.subplots(3, 1, sharex=True)
    a.plot(log.t, log.position, color=MEASURED, lw=2.4, label="measured", zorder=1)
    a.plot(log.t, log.goal, color="#999999", lw=1.0, ls=":", label="goal", zorder=0)
    b.plot(log.t, measured_velocity(log), color=MEASURED, lw=2.4, label="measured", zorder=1)
    for model, ms in study.models.items():
        col = MODEL_COLORS.get(model, "#666666")
        ode = ms.replays["ode"][i]
        a.plot(ode.t, ode.q, color=col, lw=1.2, label=f"{model} (MAE {1e3 * ode.mae:.1f} mrad)", zorder=3)
        b.plot(ode.t, ode.v, color=col, lw=1.0, zorder=3)
        c.plot(log.t, ode.q_samples - log.position, color=col, lw=1.0, label=model, zorder=3)
        mj = ms.replays.get("mujoco")
        if mj is not None:
            a.plot(mj[i].t, mj[i].q, color=col, lw=2.4, ls="--", alpha=0.5, zorder=2)
    for t0, t1 in torque_off_spans(log):
        for ax in (a, b, c):
            ax.axvspan(t0, t1, color="#dddddd", zorder=-1, lw=0)
    a.set_ylabel("position (rad)")
    a.set_title(f"{log.label}: held out of the fixed split's training (dashed: MuJoCo; grey: torque off)", fontsize=10)
    a.legend(fontsize=8, ncol=3, loc="best")
    b.set_ylabel("velocity (rad/s)")
    c.set_ylabel("simulated - measured (rad)")
    c.set_xlabel("t (s)")
    c.axhline(0.0, color="#999999", lw=0.8)
    return save_png(fig, path)


def _friction_figure(study: IdentifyStudy, transmitted: float, path: Path) -> Path:
    v_top = max(float(np.max(np.abs(measured_velocity(lg)))) for lg in study.logs)
    fig = new_figure((12.0, 5.0))
    panels = fig.subplots(1, 2)
    for ax, top, title in ((panels[0], v_top, "the logged range"), (panels[1], min(1.0, v_top), "near rest")):
        v = np.linspace(-top, top, 801)
        v = v[v != 0.0]
        for model, ms in study.models.items():
            col = MODEL_COLORS.get(model, "#666666")
            curves = np.array([steady_friction(f.plant, v, transmitted) for f in ms.fits])
            ax.fill_between(v, curves.min(axis=0), curves.max(axis=0), color=col, alpha=0.18, lw=0)
            ax.plot(v, curves[0], color=col, lw=1.6, label=f"{model} (band: {len(ms.fits)} fits)")
        ax.axhline(0.0, color="#999999", lw=0.8)
        ax.axvline(0.0, color="#999999", lw=0.8)
        ax.set_xlabel("v (rad/s)")
        ax.set_ylabel("F(v) (N m)")
        ax.set_title(title, fontsize=10)
    panels[0].legend(fontsize=8)
    fig.suptitle("identified friction in steady sliding: the fixed split's fit, the folds' band (load-dependent "
                 f"levels at {transmitted:.3g} N m carried)", fontsize=10)  # fmt: skip
    return save_png(fig, path)


def _errors_figure(report: dict, path: Path) -> Path:
    models = [m["model"] for m in report["models"]]
    fig = new_figure((9.0, 4.5))
    ax = fig.subplots(1, 1)
    x = np.arange(len(models))
    bars = [("heldout", "ode", "mae", "split MAE"), ("heldout", "ode", "rms", "split RMS"),
            ("loto", "ode", "mae", "LOTO MAE"), ("loto", "ode", "rms", "LOTO RMS")]  # fmt: skip
    width = 0.2
    for k, (where, eng, what, label) in enumerate(bars):
        vals = [1e3 * (m[where].get(eng) or {}).get(what, np.nan) for m in report["models"]]
        ax.bar(x + (k - 1.5) * width, vals, width, label=label,
               color=list(OKABE_ITO.values())[k + 1], alpha=0.9)  # fmt: skip
    ax.set_xticks(x, models)
    ax.set_ylabel("held-out position error (mrad)")
    ax.set_title("held-out errors per model (ODE; MuJoCo agrees to rounding)", fontsize=10)
    ax.legend(fontsize=8)
    return save_png(fig, path)


def write_identify_figures(fig_dir: str | os.PathLike[str], study: IdentifyStudy, report: dict,
                           transmitted: float) -> list[Path]:  # fmt: skip
    """Write the figures of the module docstring; returns their paths (held-out logs first).

    Args:
        fig_dir: output folder (created).
        study: the finished study.
        report: its report.json content (for the error bars).
        transmitted: the gear train's torque the load-dependent curves are drawn at, N m.
    """
    d = Path(ensure_dir(fig_dir))
    held = set(study.split.validate)
    paths = [_heldout_figure(study, i, d / f"heldout_{lg.name}.png") for i, lg in enumerate(study.logs)
             if lg.name in held]  # fmt: skip
    paths.append(_friction_figure(study, transmitted, d / "friction.png"))
    paths.append(_errors_figure(report, d / "errors.png"))
    return paths
