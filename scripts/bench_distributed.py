"""Distributed Monte Carlo: the overhead of a LocalCluster against one process at equal cores, and a large run.

``python scripts/bench_distributed.py [--quick]`` measures the overhead: the same Monte Carlo (A-origin,
1 s, 40,032 runs; --quick 2,032) in this process (numba's threads on every core) and on ``--workers`` =
the number of cores (one process and one numba thread each), alternating, medians over repeats; the
cluster's start-up is reported apart. Then the same chunks alone, in this process and on a
LocalCluster whose workers have already loaded the engine (what a long run sees after its first
chunks). ``run(quick)`` returns the dict for ``scripts/bench.py``.

``python scripts/bench_distributed.py --large N --out DIR`` runs the console command
``smc-mujoco montecarlo --scenario A-origin --n N --duration 1 --workers 2 --out DIR``, samples the
resident memory of the client and its worker processes every 0.5 s, sends Ctrl-C (SIGINT) once half
of the chunks are written, resumes with ``--resume DIR`` and checks the dataset: every run once, every
chunk recorded, and chunks recomputed in this process (the ones on both sides of the interruption and
a random few) bit-identical to their files; ``--full-check`` also runs the whole study again without
interruption into ``DIR-ref`` and compares every row.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.studies import dataset
from smc_mujoco.studies.montecarlo import McSettings, chunk_tasks, run_chunk, run_montecarlo

SCENARIO = "A-origin"
DURATION = 1.0


def overhead(n: int, chunk_size: int, repeats: int, workers: int) -> dict[str, object]:
    """Walls of the same study in one process and on a LocalCluster of ``workers``, alternating; medians."""
    sc = SCENARIOS[SCENARIO]
    run_montecarlo(sc, n=2, duration=0.01)  # compile / load the cache
    single, cluster, startup = [], [], []
    res = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_montecarlo(sc, n=n, duration=DURATION, chunk_size=chunk_size)
        single.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        dist = run_montecarlo(sc, n=n, duration=DURATION, chunk_size=chunk_size, workers=workers)
        cluster.append(time.perf_counter() - t0)
        startup.append(dist["startup_wall_s"])
        assert dist["sets"] == res["sets"], "the cluster's results differ from the single process's"
    s, c, up = statistics.median(single), statistics.median(cluster), statistics.median(startup)
    return {
        "n_runs": res["n_runs"],
        "chunk_size": chunk_size,
        "workers": workers,
        "steps": res["steps"],
        "single_process_wall_s": s,
        "cluster_wall_s": c,
        "cluster_startup_s": up,
        "overhead": c / s - 1.0,
        "overhead_without_startup": (c - up) / s - 1.0,
        "single_plant_steps_per_s": res["n_runs"] * res["steps"] / s,
        "repeats": repeats,
    }


def _warm_worker() -> None:
    """Import the engine and load numba's cached kernel in a worker process (what its first chunk pays)."""
    import numba

    numba.set_num_threads(1)
    run_montecarlo(SCENARIOS[SCENARIO], n=0, duration=0.01)


def steady(n: int, chunk_size: int, repeats: int, workers: int) -> dict[str, object]:
    """The chunks alone: in this process, then on a LocalCluster whose workers are warm; medians, alternating."""
    from smc_mujoco.studies.distributed import ChunkRunner

    sc = SCENARIOS[SCENARIO]
    tasks = chunk_tasks(sc, McSettings(engine="ode", friction="callback", n=n, seed=0, chunk_size=chunk_size,
                                       duration=DURATION, dt=None))  # fmt: skip
    items = [(t.index, t) for t in tasks]
    here, there = [], []
    with ChunkRunner(workers) as cluster:
        cluster.client.run(_warm_worker)
        for _ in range(repeats):
            t0 = time.perf_counter()
            a = {k: cols for k, (cols, _) in ChunkRunner(1).map(run_chunk, items)}
            here.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            b = {k: cols for k, (cols, _) in cluster.map(run_chunk, items)}
            there.append(time.perf_counter() - t0)
            assert all(np.array_equal(a[k]["max_abs_e1"], b[k]["max_abs_e1"]) for k in a)
    h, c = statistics.median(here), statistics.median(there)
    return {"single_process_wall_s": h, "warm_cluster_wall_s": c, "overhead": c / h - 1.0, "repeats": repeats}


def run(quick: bool = False) -> dict[str, object]:
    """Measure and print the overhead; returns every figure."""
    cores = os.cpu_count() or 1
    # a study long enough that the cluster's start (a few seconds) is what a real run pays for it: about a minute
    n, chunk, reps = (2000, 500, 1) if quick else (40000, 2000, 2)
    out = overhead(n, chunk, reps, max(2, cores))
    out["steady"] = steady(n // 5, chunk, reps, max(2, cores))
    print(f"{'case':36}{'wall s':>10}")
    print(f"{'one process, ' + str(cores) + ' numba threads':36}{out['single_process_wall_s']:>10.2f}")
    print(f"{'LocalCluster, ' + str(out['workers']) + ' x 1 thread':36}{out['cluster_wall_s']:>10.2f}")
    print(f"{'  of which cluster start-up':36}{out['cluster_startup_s']:>10.2f}")
    st = out["steady"]
    print(f"{'chunks alone, one process':36}{st['single_process_wall_s']:>10.2f}")
    print(f"{'chunks alone, warm LocalCluster':36}{st['warm_cluster_wall_s']:>10.2f}")
    print(f"overhead of the command {out['overhead']:+.1%} ({out['overhead_without_startup']:+.1%} without start-up); "
          f"of the chunks on warm workers {st['overhead']:+.1%}; target <= 10 %")  # fmt: skip
    return out


class _Peak(threading.Thread):
    """Samples the resident memory of a process and all its descendants; keeps the largest sum."""

    def __init__(self, pid: int) -> None:
        super().__init__(daemon=True)
        self.pid, self.peak, self.samples, self._halt = pid, 0, 0, threading.Event()

    def run(self) -> None:
        import psutil

        try:
            root = psutil.Process(self.pid)
        except psutil.NoSuchProcess:
            return
        while not self._halt.is_set():
            total = 0
            try:
                for p in [root, *root.children(recursive=True)]:
                    try:
                        total += p.memory_info().rss
                    except psutil.NoSuchProcess:
                        continue
            except psutil.NoSuchProcess:
                return
            self.peak = max(self.peak, total)
            self.samples += 1
            self._halt.wait(0.5)

    def stop(self) -> int:
        self._halt.set()
        self.join()
        return self.peak


def _command(n: int, folder: Path, first: bool, workers: int) -> list[str]:
    exe = shutil.which("smc-mujoco")
    cmd = [exe] if exe else [sys.executable, "-m", "smc_mujoco"]
    return [*cmd, "montecarlo", "--scenario", SCENARIO, "--n", str(n), "--duration", str(DURATION),
            "--workers", str(workers), "--out" if first else "--resume", str(folder), "--json"]  # fmt: skip


def _run(cmd: list[str], *, stop_at: int | None = None, folder: Path | None = None) -> dict[str, object]:
    """Run the command; with ``stop_at``, Ctrl-C once that many chunk files exist. Wall, exit code, peak RSS."""
    t0 = time.perf_counter()
    # a job started in the background inherits an ignored SIGINT; give the command Ctrl-C back
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    peak = _Peak(proc.pid)
    peak.start()
    if stop_at is not None:
        while proc.poll() is None and not (folder.is_dir() and len(dataset.done_chunks(folder)) >= stop_at):
            time.sleep(0.2)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    return {"rc": proc.returncode, "wall_s": wall, "peak_rss_bytes": peak.stop(), "stdout": out, "stderr": err}


def large(n: int, folder: Path, workers: int, full_check: bool, seed_check: int = 0) -> dict[str, object]:
    """The large run: Ctrl-C at half-way, resume, identity checks. Returns the figures."""
    sc = SCENARIOS[SCENARIO]
    settings = McSettings(engine="ode", friction="callback", n=n, seed=0, chunk_size=2000, duration=DURATION, dt=None)
    n_chunks = len(chunk_tasks(sc, settings))
    first = _run(_command(n, folder, True, workers), stop_at=n_chunks // 2, folder=folder)
    cut = sorted(dataset.done_chunks(folder))
    second = _run(_command(n, folder, False, workers))
    if second["rc"] != 0:
        raise SystemExit(f"resume failed ({second['rc']}): {second['stderr'][-500:]}")
    res = json.loads(second["stdout"])
    manifest = json.loads((folder / dataset.MANIFEST).read_text())
    runs = dataset.read_column(folder, "run")
    check: dict[str, object] = {
        "chunks_done_at_ctrl_c": len(cut),
        "ctrl_c_exit": first["rc"],
        "every_chunk_in_manifest": manifest["done"] == list(range(n_chunks)),
        "every_run_once": bool(np.array_equal(np.sort(runs), np.arange(n + 32))),
    }
    # chunks recomputed here: both sides of the interruption and a few at random
    tasks = chunk_tasks(sc, settings)
    rng = np.random.default_rng(seed_check)
    picks = sorted({cut[-1], min(cut[-1] + 1, n_chunks - 1),
                    *rng.choice(n_chunks, size=min(2, n_chunks), replace=False).tolist()})  # fmt: skip
    import pyarrow.parquet as pq

    same = []
    for k in picks:
        cols, _ = run_chunk(tasks[k])
        table = pq.read_table(dataset.chunk_path(folder, k))
        same.append(all(np.array_equal(np.asarray(cols[c]), table.column(c).to_numpy(zero_copy_only=False),
                                       equal_nan=cols[c].dtype.kind == "f") for c in cols))  # fmt: skip
    check["recomputed_chunks"] = picks
    check["recomputed_chunks_identical"] = all(same)
    if full_check:
        ref = folder.with_name(folder.name + "-ref")
        whole = _run(_command(n, ref, True, workers))
        a = pq.read_table(folder).sort_by("run").to_pandas()
        b = pq.read_table(ref).sort_by("run").to_pandas()
        check["uninterrupted_run_identical"] = bool(a.equals(b))
        check["uninterrupted_wall_s"] = whole["wall_s"]
        check["uninterrupted_peak_rss_bytes"] = whole["peak_rss_bytes"]
    steps = res["steps"]
    return {
        "command": " ".join(_command(n, folder, True, workers)[-13:]),
        "n_runs": n + 32,
        "n_chunks": n_chunks,
        "steps": steps,
        "first_part_wall_s": first["wall_s"],
        "resume_wall_s": second["wall_s"],
        "first_part_peak_rss_bytes": first["peak_rss_bytes"],
        "resume_peak_rss_bytes": second["peak_rss_bytes"],
        "plant_steps_per_s_resume": res["plant_steps_per_s"],
        "delta_stayed_inside": res["sets"]["Delta"]["stayed_inside"],
        "delta_worst_margin": res["sets"]["Delta"]["worst_margin"],
        "dataset_bytes": sum(p.stat().st_size for p in folder.iterdir()),
        "checks": check,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="n = 2000 and one repeat instead of n = 40000 and two")
    ap.add_argument("--large", type=int, help="run the large study with this many samples instead of the overhead")
    ap.add_argument("--out", help="dataset folder of the large run (must not exist)")
    ap.add_argument("--workers", type=int, default=2, help="workers of the large run (default 2)")
    ap.add_argument("--full-check", action="store_true", help="also run the large study uninterrupted and compare")
    args = ap.parse_args(argv)
    if args.large:
        if not args.out:
            ap.error("--large needs --out DIR")
        out = large(args.large, Path(args.out), args.workers, args.full_check)
    else:
        out = run(quick=args.quick)
    print(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
