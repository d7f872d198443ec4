"""What recordings and figures cost: seconds to write every paper scenario's .rrd and PNGs, file sizes.

Simulates the seven paper scenarios with the ODE and MuJoCo (friction modes given by --mujoco),
then times ``write_recording`` per scenario and ``write_paper_figures`` once, against the time the
simulations themselves took in the same run. Prints a table and one JSON object.

    python scripts/bench_recording.py [--out DIR] [--mujoco callback,native] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from smc_mujoco.outputs.decimate import decimated_length
from smc_mujoco.outputs.figures import write_paper_figures
from smc_mujoco.outputs.recording import DEFAULT_MAX_POINTS, default_label, write_recording
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import engines


def run(quick: bool = False, *, out: str | None = None, modes: tuple[str, ...] = ("callback", "native"),
        repeat: int | None = None) -> dict[str, object]:  # fmt: skip
    """Time the recordings and figures of every paper scenario; print a table; return the figures."""
    repeat = repeat if repeat is not None else (1 if quick else 3)
    out = Path(out) if out else Path(tempfile.mkdtemp(prefix="bench-recording-"))
    modes = list(modes)

    runs: dict[str, dict[str, object]] = {}
    sim_s = 0.0
    for name, sc in SCENARIOS.items():
        runs[name] = {}
        jobs = [("ode", "callback")] + [("mujoco", m) for m in modes]
        for engine, friction in jobs:
            t0 = time.perf_counter()
            tr = engines.simulate(sc, engine=engine, friction=friction)
            sim_s += time.perf_counter() - t0
            runs[name][default_label(tr)] = tr

    rows = []
    for name, by_label in runs.items():
        trajs = list(by_label.values())
        path = out / f"{name}.rrd"
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            write_recording(path, trajs, scenario=SCENARIOS[name], labels=list(by_label))
            times.append(time.perf_counter() - t0)
        n = trajs[0].t.size
        rows.append(
            {
                "scenario": name,
                "runs": list(by_label),
                "samples": n,
                "rows_per_signal": decimated_length(n, DEFAULT_MAX_POINTS),
                "write_s": statistics.median(times),
                "bytes": path.stat().st_size,
            }
        )
    fig_times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        figs = write_paper_figures(out / "figures", runs)
        fig_times.append(time.perf_counter() - t0)

    print(f"{'scenario':12}{'runs':>6}{'samples':>10}{'rows':>7}{'write s':>9}{'MB':>8}")
    for r in rows:
        print(
            f"{r['scenario']:12}{len(r['runs']):>6}{r['samples']:>10}{r['rows_per_signal']:>7}"
            f"{r['write_s']:>9.3f}{r['bytes'] / 1e6:>8.2f}"
        )
    total_rec = sum(r["write_s"] for r in rows)
    total_mb = sum(r["bytes"] for r in rows) / 1e6
    fig_s = statistics.median(fig_times)
    fig_kb = sum(p.stat().st_size for p in figs) / 1e3
    print(f"recordings: {total_rec:.2f} s for {len(rows)} files, {total_mb:.1f} MB")
    print(f"figures: {fig_s:.2f} s for {len(figs)} PNGs, {fig_kb:.0f} kB")
    print(f"simulations (baseline, same run): {sim_s:.2f} s")
    return {
        "out": str(out),
        "mujoco_modes": modes,
        "repeat": repeat,
        "recordings": rows,
        "recordings_total_s": total_rec,
        "recordings_total_bytes": int(total_mb * 1e6),
        "figures_s": fig_s,
        "figures_bytes": int(fig_kb * 1e3),
        "simulations_s": sim_s,
        "ratio_outputs_to_simulation": (total_rec + fig_s) / sim_s if sim_s > 0 else None,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the files (default: a temporary one)")
    ap.add_argument("--mujoco", default="callback,native", help="MuJoCo friction modes, comma-separated ('' for none)")
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions (median reported)")
    args = ap.parse_args()
    modes = tuple(m for m in args.mujoco.split(",") if m)
    print(json.dumps(run(out=args.out, modes=modes, repeat=args.repeat)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
