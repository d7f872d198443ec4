"""Monte Carlo's summary: per-set fractions, worst runs and margin quantiles, the replay command, the text.

:class:`Summary` takes in chunks of per-run columns (:func:`smc_mujoco.studies.mc_chunks.run_chunk`) in
any order and gives the same result whatever the split; :func:`replay_command` writes the ``simulate``
command that reruns one plant alone (Monte Carlo and the worst-case search both report it).
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.studies.mc_chunks import PLANT_COLUMNS
from smc_mujoco.theory.sets import EXIT_TOL, sets_for

#: Probabilities of the margin quantiles in the summary.
QUANTILES: tuple[float, ...] = (0.0, 0.001, 0.01, 0.1, 0.5)

_ROW_KEYS: tuple[str, ...] = ("run", "chunk", "row", "seed", "kind", *PLANT_COLUMNS, "e0_e1", "e0_e2")


def _lexmin(values: NDArray[np.float64], runs: NDArray[np.int64]) -> int:
    """Position of the smallest value, ties to the smallest run index (so any chunk order gives the same)."""
    v = values.min()
    ties = np.flatnonzero(values == v)
    return int(ties[np.argmin(runs[ties])])


def _nan_reduce(fn, current: float, values: NDArray[np.float64]) -> float:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return current
    x = float(fn(finite))
    return x if math.isnan(current) else float(fn([current, x]))


class Summary:
    """Fractions, worst cases and margins over runs, accumulated chunk by chunk in any order.

    The result does not depend on how the runs are split into chunks or on their order (counts add,
    minima break ties by run index), so the summary of a dataset read from disk equals the one taken
    while the chunks came in.

    Args:
        scenario: the run's scenario (its sets).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.sets = [st for st in sets_for(scenario) if st.name != "Theta"]
        self.n = 0
        self.acc: dict[str, dict[str, Any]] = {
            st.name: {"n_in": 0, "n_stayed": 0, "worst": None, "drop": -math.inf, "exit": math.nan, "n_out": 0,
                      "n_out_stays": 0, "entry": math.nan}  # fmt: skip
            for st in self.sets
        }
        self.theta: dict[str, Any] = {"inside": 0, "hold": 0, "n_clear": 0, "clear_hold": 0, "worst": None}
        self.margins: dict[str, list[NDArray[np.float64]]] = {}

    def _keep_worst(self, slot: dict[str, Any], cols: dict[str, NDArray[Any]], idx: NDArray[np.int64],
                    margin: NDArray[np.float64]) -> None:  # fmt: skip
        j = idx[_lexmin(margin[idx], cols["run"][idx])]
        key = (float(margin[j]), int(cols["run"][j]))
        if slot["worst"] is None or key < slot["worst"][0]:
            slot["worst"] = (key, {k: cols[k][j] for k in _ROW_KEYS})

    def add(self, cols: dict[str, NDArray[Any]], *, keep_margins: bool = True) -> None:
        """Take in one chunk's columns, as :func:`~smc_mujoco.studies.mc_chunks.run_chunk` returns them.

        Args:
            cols: the chunk's per-run columns, each (n_runs,).
            keep_margins: keep each set's exact margins for :meth:`quantiles` (False when they are read back
                from the dataset instead).
        """
        self.n += len(cols["run"])
        for st in self.sets:
            a = self.acc[st.name]
            start, exact = cols[f"{st.name}_start_margin"], cols[f"{st.name}_margin"]
            started_in = start >= -EXIT_TOL
            if keep_margins:
                self.margins.setdefault(st.name, []).append(exact)
            idx = np.flatnonzero(started_in)
            if idx.size:
                a["n_in"] += idx.size
                a["n_stayed"] += int((exact[idx] >= -EXIT_TOL).sum())
                self._keep_worst(a, cols, idx, exact)
                a["drop"] = max(a["drop"], float((start[idx] - exact[idx]).max()))
                a["exit"] = _nan_reduce(np.min, a["exit"], cols[f"{st.name}_first_exit"][idx])
            out = np.flatnonzero(~started_in)
            if out.size:
                a["n_out"] += out.size
                a["n_out_stays"] += int(cols[f"{st.name}_stays_after_entry"][out].sum())
                a["entry"] = _nan_reduce(np.max, a["entry"], cols[f"{st.name}_first_entry"][out])
        if self.scenario.case == "B":
            t = self.theta
            bounds, clear = cols["Theta_bounds_margin"], cols["Theta_s0_above_chatter"].astype(bool)
            if keep_margins:
                self.margins.setdefault("Theta", []).append(bounds)
            t["inside"] += int((cols["Theta_margin"] >= -EXIT_TOL).sum())
            t["hold"] += int((bounds >= -EXIT_TOL).sum())
            t["n_clear"] += int(clear.sum())
            t["clear_hold"] += int((bounds[clear] >= -EXIT_TOL).sum())
            self._keep_worst(t, cols, np.arange(bounds.size), bounds)

    def sets_result(self, replay: dict[str, Any]) -> dict[str, Any]:
        """Per set, the keys of ``run_montecarlo(...)["sets"]``; ``replay`` holds the replay command's settings."""
        out: dict[str, Any] = {}
        n = max(self.n, 1)
        for st in self.sets:
            a = self.acc[st.name]
            r: dict[str, Any] = {"label": st.label, "started_inside": a["n_in"] / n}
            # the claim a Monte Carlo run tests: every run that starts in the set stays in it (no start: no claim)
            r["verdict"] = ("holds" if a["n_stayed"] == a["n_in"] else "fails") if a["n_in"] else None
            if a["n_in"]:
                r.update(
                    stayed_inside=a["n_stayed"] / a["n_in"],
                    n_left=a["n_in"] - a["n_stayed"],
                    worst_margin=a["worst"][0][0],
                    largest_drop_from_start=a["drop"],
                    worst=self._worst(a["worst"], replay),
                    earliest_exit=None if math.isnan(a["exit"]) else a["exit"],
                )
            if a["n_out"]:
                r.update(
                    entered_and_stayed=a["n_out_stays"] / a["n_out"],
                    latest_entry=None if math.isnan(a["entry"]) else a["entry"],
                )
            out[st.name] = r
        if self.scenario.case == "B":
            t = self.theta
            out["Theta"] = {
                "label": "Θ from each run's e(0) (Eq. 11)",
                # Eq. 7 and Eq. 10 where the theory reaches the discrete law: |s(0)| above its chatter
                "verdict": ("holds" if t["clear_hold"] == t["n_clear"] else "fails") if t["n_clear"] else None,
                "n_bounds_broken": t["n_clear"] - t["clear_hold"],
                "stayed_inside": t["inside"] / n,
                "bounds_hold": t["hold"] / n,
                "bounds_hold_s0_above_chatter": t["clear_hold"] / t["n_clear"] if t["n_clear"] else None,
                "n_s0_within_chatter": self.n - t["n_clear"],
                "worst_margin": t["worst"][0][0],
                "worst": self._worst(t["worst"], replay),
                "note": "stayed_inside: the one-sided set, whose closed face s = 0 the discrete sgn law's chatter "
                "crosses; bounds_hold: |s| <= |s(0)| (Eq. 7) and |e1| <= max(|e1(0)|, |s(0)|/lambda) (Eq. 10) at "
                "every step; bounds_hold_s0_above_chatter: the same among runs whose |s(0)| exceeds the chatter "
                "amplitude (tail max |s|)",
            }
        return out

    def _worst(self, slot: tuple[tuple[float, int], dict[str, Any]], replay: dict[str, Any]) -> dict[str, Any]:
        (margin, run), row = slot
        plant = {k: float(row[k]) for k in PLANT_COLUMNS}
        e0 = (float(row["e0_e1"]), float(row["e0_e2"]))
        return {
            "index": run,
            "kind": str(row["kind"]),
            "margin": margin,
            "plant": plant,
            "e0": list(e0),
            "chunk": int(row["chunk"]),
            "row": int(row["row"]),
            "seed": int(row["seed"]),
            "replay": replay_command(self.scenario, plant, e0, **replay),
        }

    def quantiles(self, margins: dict[str, NDArray[np.float64]] | None = None) -> dict[str, dict[str, float]]:
        """Margin quantiles per set (:data:`QUANTILES`), from ``margins`` or the margins kept by :meth:`add`."""
        if margins is None:
            margins = {k: np.concatenate(v) for k, v in self.margins.items()}
        return {k: {f"{q:g}": float(np.quantile(v, q)) for q in QUANTILES} for k, v in margins.items() if v.size}


def replay_command(
    scenario: Scenario, plant: dict[str, float], e0: tuple[float, float], *, engine: str, friction: str,
    duration: float, dt: float,
) -> str:
    """The ``smc-mujoco simulate`` command that runs one plant of a study alone (floats written exactly).

    The step is always written: ``simulate --param`` centres its box on the given plant, and the default
    step follows the box's smallest J, so without ``--dt`` the replay would take another step.
    """
    if scenario.origin:  # a design read from a file: the file, then every field of the controller and plant
        return _config_replay(scenario, plant, e0, engine=engine, friction=friction, duration=duration, dt=dt)
    args = ["smc-mujoco", "simulate", "--scenario", scenario.name, "--engine", engine]
    if friction != "callback":
        args += ["--friction", friction]
    args += ["--duration", repr(float(duration)), "--dt", repr(float(dt))]
    base = SCENARIOS.get(scenario.name)
    if base is not None:
        flags = {"law": "--law", "k": "--k", "gamma": "--gamma", "lam": "--lambda", "u_max": "--u-max",
                 "sample_rate": "--sample-rate", "discretization": "--discretization"}  # fmt: skip
        for field, flag in flags.items():
            value = getattr(scenario, field)
            if value != getattr(base, field) and value is not None:
                args += [flag, value if isinstance(value, str) else repr(float(value))]
    args += _law_inertia(scenario)
    for name in PLANT_COLUMNS:
        if plant[name] != getattr(scenario.plant, name):
            args += ["--param", f"{name}={plant[name]!r}"]
    if base is not None and scenario.e_per != base.e_per:
        args += ["--e-per", repr(float(scenario.e_per))]
    args.append(f"--e0={e0[0]!r},{e0[1]!r}")
    return shlex.join(args)


def _config_replay(
    scenario: Scenario, plant: dict[str, float], e0: tuple[float, float], *, engine: str, friction: str,
    duration: float, dt: float,
) -> str:  # fmt: skip
    """The replay of one run of a file's design: ``--config FILE`` and the controller and plant written out.

    Every gain is written (a file's ``k = "design"`` would be designed again for the replay's plant) and every
    plant parameter but those a model file supplies; ``--e0`` keeps the file's design e(0) (Omega, h).
    """
    args = ["smc-mujoco", "simulate", *shlex.split(scenario.origin), "--engine", engine, "--friction", friction]
    args += ["--duration", repr(float(duration)), "--dt", repr(float(dt))]
    args += ["--law", scenario.law, "--k", repr(float(scenario.k)), "--lambda", repr(float(scenario.lam)),
             "--e-per", repr(float(scenario.e_per))]  # fmt: skip
    if scenario.law != "sgn":
        args += ["--gamma", repr(float(scenario.gamma))]
    if math.isfinite(scenario.u_max):
        args += ["--u-max", repr(float(scenario.u_max))]
    if scenario.sample_rate is not None:
        args += ["--sample-rate", repr(float(scenario.sample_rate)), "--discretization", scenario.discretization]
    args += _law_inertia(scenario)
    for name in PLANT_COLUMNS:
        args += ["--param", f"{name}={plant[name]!r}"]
    args.append(f"--e0={e0[0]!r},{e0[1]!r}")
    return shlex.join(args)



def _law_inertia(scenario: Scenario) -> list[str]:
    """``--law-inertia J_n`` for an implicit law: ``--param J=...`` moves the box's nominal J with the plant."""
    if scenario.implicit_period == 0.0:
        return []
    return ["--law-inertia", repr(float(scenario.implicit_J))]


def broken_runs(cols: dict[str, NDArray[Any]], set_name: str) -> tuple[int, int]:
    """``(runs the set's claim covers, runs that break it)`` among a batch's columns.

    A fixed set (Gamma, Delta, Omega) claims that a run which starts in it stays in it; Theta (each run's
    own, case B), that Eq. 7 and Eq. 10 bound the run where |s(0)| exceeds the discrete sgn law's chatter
    (as Monte Carlo's verdict reads them).

    Args:
        cols: per-run columns (:func:`smc_mujoco.studies.mc_chunks.run_columns`), each (n_runs,).
        set_name: Gamma, Delta, Omega or Theta.
    """
    if set_name == "Theta":
        covered = np.asarray(cols["Theta_s0_above_chatter"], dtype=bool)
        broken = covered & (np.asarray(cols["Theta_bounds_margin"]) < -EXIT_TOL)
    else:
        covered = np.asarray(cols[f"{set_name}_start_margin"]) >= -EXIT_TOL
        broken = covered & (np.asarray(cols[f"{set_name}_margin"]) < -EXIT_TOL)
    return int(covered.sum()), int(broken.sum())


def worst_rows(columns: Iterable[dict[str, NDArray[Any]]], value: str, *, largest: bool) -> dict[str, Any] | None:
    """The row with the largest (or smallest) finite ``value`` over chunks of columns, ties to the smallest run."""
    best: tuple[float, int] | None = None
    row: dict[str, Any] | None = None
    for cols in columns:
        v = np.asarray(cols[value], dtype=np.float64)
        v = -v if largest else v
        ok = np.flatnonzero(np.isfinite(v))
        if not ok.size:
            continue
        j = ok[_lexmin(v[ok], cols["run"][ok])]
        key = (float(v[j]), int(cols["run"][j]))
        if best is None or key < best:
            best, row = key, {k: (c[j].item() if hasattr(c[j], "item") else c[j]) for k, c in cols.items()}
    return row


def format_result(res: dict[str, Any]) -> str:
    """A few lines for people."""
    lines = [
        f"{res['scenario']} ({res['engine']}/{res['friction']}): {res['n_runs']} runs ({res['n_vertices']} vertices + "
        f"{res['n_samples']} samples, seed {res['seed']}), e(0) drawn in {res['start_set']}, {res['duration']:g} s, "
        f"dt = {res['dt']:.3g} s; {res['n_chunks']} chunks on {res['where']}",
    ]
    for name, r in res["sets"].items():
        parts = [f"{name:6} {r['label']}", {"holds": "holds", "fails": "FAILS"}.get(r.get("verdict"), "no verdict")]
        if "stayed_inside" in r:
            parts.append(f"stayed inside {r['stayed_inside']:.1%}")
        if "bounds_hold" in r:
            parts.append(f"Eq. 7/10 bounds hold {r['bounds_hold']:.1%}")
            if r.get("bounds_hold_s0_above_chatter") is not None:
                parts.append(f"{r['bounds_hold_s0_above_chatter']:.1%} where |s(0)| exceeds the chatter")
        if "entered_and_stayed" in r:
            parts.append(f"entered and stayed {r['entered_and_stayed']:.1%}")
        if "worst_margin" in r:
            w = r["worst"]
            e0 = f"({w['e0'][0]:.4g}, {w['e0'][1]:.4g})"
            parts.append(f"worst margin {r['worst_margin']:.4g} ({w['kind']} {w['index']}, e0 = {e0})")
        lines.append("; ".join(parts))
        if "worst" in r:
            lines.append(f"       replay: {r['worst']['replay']}")
    failed = [f"{name} ({r['n_left']} runs left it)" if "n_left" in r else
              f"{name} ({r['n_bounds_broken']} runs broke Eq. 7 or Eq. 10)"
              for name, r in res["sets"].items() if r.get("verdict") == "fails"]  # fmt: skip
    theta = "; Eq. 7 and Eq. 10 held where |s(0)| exceeds the chatter" if "Theta" in res["sets"] else ""
    lines.append(f"verdict: fails: {', '.join(failed)}" if failed else
                 f"verdict: holds (no run that started in a set left it{theta})")  # fmt: skip
    if res.get("dataset"):
        lines.append(f"dataset: {res['dataset']} ({res['chunks_run']} chunks run now, {res['chunks_resumed']} resumed)")
    rate = res["plant_steps_per_s"]
    lines.append(
        f"wall {res['wall_s']:.2f} s, {rate:.3g} plant-steps/s ({res['steps']} steps x {res['n_runs']} runs)"
        if rate == rate else f"wall {res['wall_s']:.2f} s (every chunk was already done)"
    )
    return "\n".join(lines)
