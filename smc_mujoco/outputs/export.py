"""A trajectory as a table on disk: Parquet, CSV or NumPy's .npz, chosen by the file's extension.

One file holds every engine's run of one plant, one row per recorded sample, with the columns of
:data:`COLUMNS` and an ``engine`` column saying which run the row belongs to. Pandas, polars and duckdb
read the Parquet and CSV files without anything of ours; ``numpy.load`` reads the .npz (no pickle).
Floats are written so that they read back bit for bit (CSV with 17 significant digits).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError

#: Numeric columns, in order: time, position, reference, velocity, errors, s, control, friction (SI units).
COLUMNS: tuple[str, ...] = ("t", "x", "x_d", "v", "v_d", "e1", "e2", "s", "u", "F")

#: Units of :data:`COLUMNS`.
UNITS: dict[str, str] = {
    "t": "s", "x": "rad", "x_d": "rad", "v": "rad/s", "v_d": "rad/s",
    "e1": "rad", "e2": "rad/s", "s": "rad/s", "u": "N m", "F": "N m",
}  # fmt: skip

#: The file formats, by extension.
EXTENSIONS: tuple[str, ...] = (".parquet", ".csv", ".npz")


def export_path(text: str, flag: str = "--trajectory") -> str:
    """``text`` if it names a file with one of :data:`EXTENSIONS`; UsageError otherwise (cheap: no I/O).

    Args:
        text: the file name.
        flag: the command-line flag that gave it, as the message names it.
    """
    suffix = Path(text).suffix.lower()
    if suffix not in EXTENSIONS:
        raise UsageError(
            f"{flag} {text!r} has an unknown extension {suffix or '(none)'!r}; allowed: {', '.join(EXTENSIONS)}"
        )
    return text


def trajectory_columns(trajs: dict[str, object]) -> dict[str, NDArray]:
    """The rows of every engine's trajectory, stacked: ``{column: (n_rows,) array}`` plus ``engine``.

    Args:
        trajs: ``{engine label: Trajectory}``, each a batch of one plant
            (:class:`smc_mujoco.sim.trajectory.Trajectory`, e.g. ``traj.plant(i)``).

    Returns:
        float64 arrays for :data:`COLUMNS` and a str array ``engine``, in the order of ``trajs``.
    """
    if not trajs:
        raise UsageError("no trajectory to export; give at least one engine's run")
    parts: dict[str, list[NDArray]] = {c: [] for c in (*COLUMNS, "engine")}
    for label, tr in trajs.items():
        if tr.n_plants != 1:
            raise UsageError(
                f"the {label!r} trajectory holds {tr.n_plants} plants; export one plant at a time (traj.plant(i))"
            )
        signals = {
            "t": tr.t, "x": tr.x[0], "x_d": tr.xd, "v": tr.v[0], "v_d": tr.vd,
            "e1": tr.e1[0], "e2": tr.e2[0], "s": tr.s[0], "u": tr.u[0], "F": tr.friction[0],
        }  # fmt: skip
        for c in COLUMNS:
            parts[c].append(np.asarray(signals[c], dtype=np.float64))
        parts["engine"].append(np.full(tr.t.shape[0], str(label)))
    return {c: np.concatenate(v) for c, v in parts.items()}


def write_trajectory(path: str | os.PathLike[str], trajs: dict[str, object]) -> Path:
    """Write ``trajs`` to ``path`` (atomically) in the format its extension names.

    Args:
        path: a ``.parquet``, ``.csv`` or ``.npz`` file.
        trajs: ``{engine label: Trajectory}`` of one plant each (see :func:`trajectory_columns`).

    Returns:
        the path written.

    Raises:
        UsageError: an unknown extension, no trajectory, or a trajectory of several plants.
    """
    from smc_mujoco.files import atomic_path

    suffix = Path(export_path(str(path))).suffix.lower()
    cols = trajectory_columns(trajs)
    with atomic_path(path) as tmp:
        if suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            fields = [pa.field(c, pa.float64(), metadata={"unit": UNITS[c]}) for c in COLUMNS]
            fields.append(pa.field("engine", pa.string()))
            table = pa.table([*(cols[c] for c in COLUMNS), cols["engine"].tolist()], schema=pa.schema(fields))
            pq.write_table(table, tmp)
        elif suffix == ".csv":
            with tmp.open("w", encoding="utf-8", newline="") as fh:
                fh.write(",".join((*COLUMNS, "engine")) + "\n")
                numbers = np.column_stack([cols[c] for c in COLUMNS])
                for row, engine in zip(numbers, cols["engine"], strict=True):
                    fh.write(",".join(repr(float(x)) for x in row) + f",{engine}\n")
        else:
            with tmp.open("wb") as fh:  # a file object: np.savez would append .npz to the temporary name
                np.savez(fh, **cols)
    return Path(path)


def export_arg(flag: str):
    """:func:`export_path` as an argparse ``type=`` of ``flag``: a bad extension is refused before anything runs.

    Args:
        flag: the flag whose values it parses, as its message names it.

    Returns:
        the ``type=`` function: file name -> file name.
    """
    import argparse

    def parse(text: str) -> str:
        try:
            return export_path(text, flag)
        except UsageError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse
