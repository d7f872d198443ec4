"""The identification's report: report.json content (:func:`identify_report`) and report.md (:func:`format_markdown`).

Per model: the fixed split's held-out MAE and RMS of position in both engines, the same over the
leave-one-trajectory-out folds (each log scored by the fold that held it out), the fits' wall and CPU
times, the parameters with their spread over the folds; per log, each model's errors; the ranking by
held-out MAE (ODE), stated with its numbers whatever it is; the engines' largest disagreement over
every step of every replay; the identified plant that ``identified.toml`` carries.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from smc_mujoco.files import format_value, jsonable
from smc_mujoco.sim.bench.plant import UNITS, fitted_names
from smc_mujoco.studies.identify.design import IdentifiedPlant
from smc_mujoco.studies.identify.study import IdentifyStudy, ModelStudy

#: The agreement the engines must reach on every replay, rad.
AGREEMENT_BOUND = 1e-9


def _errors(replays: list, names: set[str] | None = None) -> dict[str, float]:
    """Mean MAE and mean RMS over the replays of the logs ``names`` (all when None), rad."""
    chosen = [r for r in replays if names is None or r.log in names]
    return {"mae": float(np.mean([r.mae for r in chosen])), "rms": float(np.mean([r.rms for r in chosen]))}


def _spread(ms: ModelStudy, names: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Each parameter over the fits (the fixed split and each fold): values, mean, std, min, max."""
    out: dict[str, dict[str, Any]] = {}
    for n in names:
        vals = {"split": float(getattr(ms.split.plant, n))}
        vals.update({k: float(getattr(f.plant, n)) for k, f in ms.folds.items()})
        arr = np.array(list(vals.values()))
        out[n] = {"unit": UNITS[n], "values": vals, "mean": float(arr.mean()), "std": float(arr.std(ddof=1))
                  if arr.size > 1 else 0.0, "min": float(arr.min()), "max": float(arr.max())}  # fmt: skip
    return out


def _model_entry(study: IdentifyStudy, ms: ModelStudy) -> dict[str, Any]:
    held = set(study.split.validate)
    names = fitted_names(ms.model, study.bench.drive)
    entry: dict[str, Any] = {
        "model": ms.model,
        "params": {n: float(getattr(ms.split.plant, n)) for n in names},
        "train_objective": ms.split.objective,
        "heldout": {eng: _errors(runs, held) for eng, runs in ms.replays.items()},
        "loto": {eng: _errors(runs) for eng, runs in ms.fold_replays.items()},
        "fit": {
            "wall_s": sum(f.wall_s for f in ms.fits), "cpu_s": sum(f.cpu_s for f in ms.fits),
            "evaluations": sum(f.evaluations for f in ms.fits),
            "fits": [{"fold": k, "objective": f.objective, "evaluations": f.evaluations, "wall_s": f.wall_s,
                      "cpu_s": f.cpu_s, "stop": f.stop} for k, f in [("split", ms.split), *ms.folds.items()]],
        },  # fmt: skip
        "spread": _spread(ms, names),
    }
    logs = []
    for i, lg in enumerate(study.logs):
        row: dict[str, Any] = {"log": lg.name, "label": lg.label, "heldout": lg.name in held}
        for eng, runs in ms.replays.items():
            row[eng] = {"mae": runs[i].mae, "rms": runs[i].rms}
        for eng, runs in ms.fold_replays.items():
            row[f"loto_{eng}"] = {"mae": runs[i].mae, "rms": runs[i].rms}
        logs.append(row)
    entry["logs"] = logs
    return entry


def ranking_sentence(models: list[dict[str, Any]]) -> str:
    """The ranking by held-out MAE (ODE), with the numbers."""
    order = sorted(models, key=lambda m: m["heldout"]["ode"]["mae"])
    parts = [f"{m['model']} {m['heldout']['ode']['mae'] * 1e3:.2f} mrad" for m in order]
    loto = sorted(models, key=lambda m: m["loto"]["ode"]["mae"]) if all(m["loto"] for m in models) else []
    text = "Ranking by held-out MAE of the fixed split (ODE): " + " < ".join(parts) + "."
    if loto:
        text += " Over leave-one-trajectory-out: " + " < ".join(
            f"{m['model']} {m['loto']['ode']['mae'] * 1e3:.2f} mrad" for m in loto) + "."  # fmt: skip
    return text


def identify_report(study: IdentifyStudy, ip: IdentifiedPlant, *, source: str, logs: str,
                    files: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """The report.json content of an identification.

    Args:
        study: the finished study.
        ip: the identified plant.
        source: the bench's experiment file.
        logs: the logs as the command was given them.
        files: the files written beside the report (figures, recording, identified.toml, MJCF).
    """
    from smc_mujoco.files import versions

    models = [_model_entry(study, ms) for ms in study.models.values()]
    agree = study.agreement()
    replays = sum(len(runs.get("ode", [])) for ms in study.models.values() for runs in (ms.replays, ms.fold_replays))
    b = study.bench
    return jsonable({
        "schema_version": 1, "tool": "smc-mujoco identify", "source": source, "logs": logs, "provenance": versions(),
        "bench": {"mass_kg": b.mass, "length_m": b.length, "inertia_kg_m2": b.load_inertia, "gravity": b.gravity,
                  "drive": b.drive, "dt_s": b.dt, "models": list(b.models)},
        "n_logs": len(study.logs),
        "split": {"train": list(study.split.train), "validate": list(study.split.validate)},
        "folds": [{"name": f.name, "train": list(f.train), "validate": list(f.validate)} for f in study.folds],
        "models": models, "ranking": [m["model"] for m in sorted(models, key=lambda m: m["heldout"]["ode"]["mae"])],
        "ranking_text": ranking_sentence(models),
        "engines": {"max_abs_dq_rad": agree, "replays": replays, "bound_rad": AGREEMENT_BOUND,
                    "holds": bool(agree <= AGREEMENT_BOUND) if agree == agree else None},
        "identified": {"model": ip.model, "plant": ip.plant.as_dict(),
                       "ranges": {k: list(v) for k, v in ip.ranges.items()}, "u_max": ip.u_max,
                       "transmitted_torque": list(ip.transmitted), "heldout_mae": ip.heldout_mae},
        "settings": {"budget": study.budget, "quick": study.quick, "seed": study.seed, "dt_s": b.dt,
                     "cpus": os.cpu_count(), "load_average": list(os.getloadavg())},
        "timings_s": study.timings, "files": files,
    })  # fmt: skip


def _mrad(x: Any) -> str:
    return "-" if x is None else f"{1e3 * x:.2f}"


def main_table(report: dict[str, Any]) -> list[str]:
    """The Markdown table of held-out errors per model and engine, with the fits' times."""
    out = ["| model | held-out MAE ODE | RMS ODE | MAE MuJoCo | RMS MuJoCo | LOTO MAE ODE | LOTO RMS ODE | "
           "LOTO MAE MuJoCo | fits: wall / CPU | evaluations |",
           "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for m in report["models"]:
        h, lo = m["heldout"], m["loto"]
        mj, lmj = h.get("mujoco", {}), lo.get("mujoco", {})
        out.append(f"| {m['model']} | {_mrad(h['ode']['mae'])} | {_mrad(h['ode']['rms'])} | {_mrad(mj.get('mae'))} | "
                   f"{_mrad(mj.get('rms'))} | {_mrad(lo.get('ode', {}).get('mae'))} | "
                   f"{_mrad(lo.get('ode', {}).get('rms'))} | {_mrad(lmj.get('mae'))} | "
                   f"{m['fit']['wall_s']:.1f} s / {m['fit']['cpu_s']:.1f} s | {m['fit']['evaluations']} |")  # fmt: skip
    return out


def per_log_rows(report: dict[str, Any], what: str) -> list[str]:
    """Markdown rows of each log's ``what`` ("mae" or "rms") per model, ODE / MuJoCo, mrad."""
    rows = []
    for i, row in enumerate(report["models"][0]["logs"] if report["models"] else []):
        cells = [f"{_mrad(m['logs'][i]['ode'][what])} / {_mrad(m['logs'][i].get('mujoco', {}).get(what))}"
                 for m in report["models"]]  # fmt: skip
        rows.append(f"| {row['label']}{' *' if row['heldout'] else ''} | " + " | ".join(cells) + " |")
    return rows


def format_markdown(report: dict[str, Any]) -> str:
    """report.md of an identification (errors in mrad, times in s)."""
    b, e, ip, st = report["bench"], report["engines"], report["identified"], report["settings"]
    agree = "not run (--no-mujoco)" if e["max_abs_dq_rad"] is None else (
        f"{e['max_abs_dq_rad']:.2g} rad over every step of {e['replays']} replays "
        f"({'within' if e['holds'] else 'BEYOND'} {e['bound_rad']:g} rad)")  # fmt: skip
    out = [
        "# Identification of the bench",
        "",
        f"{report['n_logs']} logs ({report['logs']}), bench {report['source']}: m = {b['mass_kg']:g} kg at l = "
        f"{b['length_m']:g} m, J_L = {b['inertia_kg_m2']:.4g} kg m², {b['drive']} drive, RK4 at dt = {b['dt_s']:g} s.",
        "",
        f"Fixed split: trained on {len(report['split']['train'])} logs, held out {len(report['split']['validate'])}; "
        f"{len(report['folds'])} leave-one-trajectory-out folds. CMA-ES: {st['budget']} evaluations a fixed-split "
        f"fit{' (--quick)' if st['quick'] else ''}, seed {st['seed']}. Errors in mrad.",
        "",
        *main_table(report),
        "",
        report["ranking_text"],
        "",
        f"Engines (MuJoCo - ODE, position): {agree}.",
        "",
        "## Parameters (fixed split) and their spread over the folds",
        "",
        "| model | parameter | unit | fixed split | mean | std | min | max |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in report["models"]:
        for n, s in m["spread"].items():
            out.append(f"| {m['model']} | {n} | {s['unit']} | {s['values']['split']:.4g} | {s['mean']:.4g} | "
                       f"{s['std']:.3g} | {s['min']:.4g} | {s['max']:.4g} |")  # fmt: skip
    for what in ("mae", "rms"):
        out += ["", f"## Per log: {what.upper()} (mrad) of the fixed split's fit, ODE / MuJoCo; * held out", "",
                "| log | " + " | ".join(m["model"] for m in report["models"]) + " |",
                "|---|" + "---|" * len(report["models"])]  # fmt: skip
        out += per_log_rows(report, what)
    out += ["", "## The identified plant (identified.toml)", "",
            f"Friction from the {ip['model']} fit (held-out MAE {_mrad(ip['heldout_mae'])} mrad); plant "
            f"{format_value(ip['plant'])}; u_max = {ip['u_max']:.4g} N m (stall torque); the gear train carried "
            f"{ip['transmitted_torque'][0]:.3g} to {ip['transmitted_torque'][2]:.3g} N m (median "
            f"{ip['transmitted_torque'][1]:.3g}). Box: " + ", ".join(
                f"{k} [{lo:.4g}, {hi:.4g}]" for k, (lo, hi) in ip["ranges"].items()) + ".", ""]  # fmt: skip
    out += [f"Timings: {format_value(report['timings_s'])} s on {st['cpus']} CPUs, load average "
            f"{', '.join(f'{x:.2f}' for x in st['load_average'])} at the end.", ""]  # fmt: skip
    return "\n".join(out)
