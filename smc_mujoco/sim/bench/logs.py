"""Measured servo logs: JSON (the format of the XL330 pendulum logs) or CSV (anyone's bench).

A JSON log is one object with ``entries``, a list of samples each holding ``timestamp`` (s),
``position`` and ``goal_position`` (rad), optionally ``torque_enable``, ``speed`` (rad/s) and
``input_volts`` (V); beside them ``kp``, ``vin`` (V), ``trajectory``, ``mass`` (kg) and ``length`` (m).
A CSV log has a header line naming its columns: ``t`` (or ``timestamp``), ``position``,
``goal_position``, optionally ``torque_enable`` (1/0 or true/false), ``speed`` and ``input_volts``.

:func:`read_log` checks a file and returns a :class:`MeasuredLog`; every problem is one
:class:`~smc_mujoco.errors.UsageError` line that names the file, the sample and what is allowed.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError

#: Fewest samples a log may have.
MIN_LOG_SAMPLES = 10
#: The columns (or entry keys) a log must have, and those it may have.
REQUIRED = ("timestamp", "position", "goal_position")
OPTIONAL = ("torque_enable", "speed", "input_volts")
_CSV_TIME = ("t", "timestamp")


@dataclass(frozen=True, eq=False)
class MeasuredLog:
    """One measured run of the bench.

    Attributes:
        name: the file's name without its suffix.
        trajectory: the trajectory's name (the JSON's ``trajectory``, else :attr:`name`).
        kp: the firmware gain the log states, or None.
        vin: the supply voltage the log states, V, or None.
        mass: the pendulum mass the log states, kg, or None.
        length: the pendulum length the log states, m, or None.
        t: (n,) sample times from the first sample, s (t[0] = 0, increasing).
        position: (n,) measured position, rad.
        goal: (n,) goal position, rad.
        enable: (n,) whether torque was enabled.
        speed: (n,) the servo's velocity estimate, rad/s, or None.
        volts: (n,) measured supply voltage, V, or None.
        source: the file it was read from.
    """

    name: str
    trajectory: str
    kp: float | None
    vin: float | None
    mass: float | None
    length: float | None
    t: NDArray[np.float64]
    position: NDArray[np.float64]
    goal: NDArray[np.float64]
    enable: NDArray[np.bool_]
    speed: NDArray[np.float64] | None
    volts: NDArray[np.float64] | None
    source: str

    @property
    def duration(self) -> float:
        """Time from the first sample to the last, s."""
        return float(self.t[-1])

    @property
    def label(self) -> str:
        """``trajectory kp=K`` (the name where no kp is stated)."""
        return f"{self.trajectory} kp={self.kp:g}" if self.kp is not None else self.name


def _number(where: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UsageError(f"{where}: {key}={value!r} is not a number")
    x = float(value)
    if not math.isfinite(x):
        raise UsageError(f"{where}: {key}={value!r} is not finite")
    return x


def _flag(where: str, value: object) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in ("0", "1", "true", "false"):
        return value.strip().lower() in ("1", "true")
    raise UsageError(f"{where}: torque_enable={value!r} is not allowed; allowed: true/false or 1/0")


def _columns(src: str, rows: Sequence[dict[str, object]], where: Sequence[str]) -> dict[str, NDArray]:
    """The checked columns of ``rows`` (one dict per sample; ``where[i]`` names sample i in messages)."""
    out: dict[str, NDArray] = {}
    for key in REQUIRED + OPTIONAL:
        if key not in rows[0]:
            continue
        if key == "torque_enable":
            out[key] = np.array([_flag(w, r[key]) for r, w in zip(rows, where, strict=True)], dtype=bool)
        else:
            out[key] = np.array([_number(w, key, r[key]) for r, w in zip(rows, where, strict=True)])
    t = out["timestamp"]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        name = "timestamp" if src.lower().endswith(".json") else "t"
        raise UsageError(
            f"{where[i]}: {name}={float(t[i])!r} does not follow {float(t[i - 1])!r}; the times must increase strictly"
        )
    return out


def _check_count(src: str, n: int) -> None:
    if n < MIN_LOG_SAMPLES:
        raise UsageError(f"{src}: {n} samples; a log needs at least {MIN_LOG_SAMPLES}")


def _read_json(p: Path) -> tuple[dict[str, object], list[dict[str, object]], list[str]]:
    src = str(p)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{src}: cannot be read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"{src}:{exc.lineno}:{exc.colno}: {exc.msg} (JSON syntax)") from None
    if not isinstance(doc, dict) or "entries" not in doc:
        raise UsageError(f"{src}: a JSON log is an object with 'entries' (a list of samples)")
    entries = doc["entries"]
    if not isinstance(entries, list):
        raise UsageError(f"{src}: entries={type(entries).__name__} must be a list of samples")
    if not entries:
        raise UsageError(f"{src}: entries is empty; a log needs at least {MIN_LOG_SAMPLES} samples")
    where = [f"{src}: entry {i}" for i in range(len(entries))]
    keys = None
    for e, w in zip(entries, where, strict=True):
        if not isinstance(e, dict):
            raise UsageError(f"{w} is not an object of timestamp, position, goal_position")
        missing = [k for k in REQUIRED if k not in e]
        if missing:
            raise UsageError(f"{w} has no {missing[0]!r}; each entry needs {', '.join(REQUIRED)}")
        present = tuple(k for k in OPTIONAL if k in e)
        if keys is None:
            keys = present
        elif present != keys:
            odd = sorted(set(present) ^ set(keys))[0]
            raise UsageError(f"{w}: {odd!r} is in some entries and not in others; give it in every entry or none")
    return doc, entries, where


def _read_csv(p: Path) -> tuple[dict[str, object], list[dict[str, object]], list[str]]:
    src = str(p)
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            lines = [(i, row) for i, row in enumerate(csv.reader(fh), start=1)
                     if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]  # fmt: skip
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{src}: cannot be read: {exc}") from None
    need = "a CSV log needs a header naming t, position, goal_position (optional torque_enable, speed, input_volts)"
    if not lines:
        raise UsageError(f"{src}: the file is empty; {need}")
    header = [c.strip().lower() for c in lines[0][1]]
    names = ["timestamp" if c in _CSV_TIME else c for c in header]
    for key in REQUIRED:
        if key not in names:
            shown = "t" if key == "timestamp" else key
            raise UsageError(f"{src}: no column {shown!r} (found {', '.join(header)}); {need}")
    if len(set(names)) < len(names):
        raise UsageError(f"{src}: a column is named twice in the header {', '.join(header)}")
    rows, where = [], []
    for line_no, row in lines[1:]:
        if len(row) != len(names):
            raise UsageError(f"{src}:{line_no}: {len(row)} cells for the header's {len(names)} columns")
        cells: dict[str, object] = {}
        for name, cell in zip(names, row, strict=True):
            text = cell.strip()
            if name not in REQUIRED + OPTIONAL:
                continue  # a column of the user's own: not the bench's business
            if name == "torque_enable":
                cells[name] = text
                continue
            try:
                cells[name] = float(text)
            except ValueError:
                raise UsageError(f"{src}:{line_no}: {name}={text!r} is not a number") from None
        rows.append(cells)
        where.append(f"{src}:{line_no}")
    if not rows:
        raise UsageError(f"{src}: a header and no samples; a log needs at least {MIN_LOG_SAMPLES}")
    return {}, rows, where


def read_log(path: str | os.PathLike[str]) -> MeasuredLog:
    """Read and check one log (``.json`` or ``.csv``; see the module docstring).

    Raises:
        UsageError: a missing or unreadable file, another suffix, a syntax error, fewer than
            :data:`MIN_LOG_SAMPLES` samples, a missing key or column, a value that is not a finite number,
            times that do not increase strictly, or a bad ``kp`` / ``vin`` / ``mass`` / ``length``.
    """
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise UsageError(f"log {src!r} does not exist; give a .json or .csv log")
    if p.suffix.lower() not in (".json", ".csv"):
        raise UsageError(f"log {src!r} has the suffix {p.suffix!r}; allowed: .json, .csv")
    meta, rows, where = _read_json(p) if p.suffix.lower() == ".json" else _read_csv(p)
    stated: dict[str, float | None] = {}
    for key in ("kp", "vin", "mass", "length"):
        value = meta.get(key)
        stated[key] = None if value is None else _number(src, key, value)
        if stated[key] is not None and stated[key] <= 0:
            raise UsageError(f"{src}: {key}={value!r} must be > 0")
    cols = _columns(src, rows, where)
    _check_count(src, len(rows))  # last: a short log with a bad sample names the sample
    trajectory = meta.get("trajectory", p.stem)
    t = cols["timestamp"]
    return MeasuredLog(
        name=p.stem, trajectory=str(trajectory), kp=stated["kp"], vin=stated["vin"], mass=stated["mass"],
        length=stated["length"], t=t - t[0], position=cols["position"], goal=cols["goal_position"],
        enable=cols.get("torque_enable", np.ones(t.shape, dtype=bool)), speed=cols.get("speed"),
        volts=cols.get("input_volts"), source=src,
    )  # fmt: skip


def _index(p: Path) -> list[dict[str, str]] | None:
    """The rows of a CSV whose header has a ``file`` column (a folder's index of its logs); None otherwise."""
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error):
        return None
    if not rows or "file" not in rows[0]:
        return None
    return [{k.strip(): (v or "").strip() for k, v in r.items() if k} for r in rows]


def _indexed(folder: Path, index: Path, rows: list[dict[str, str]]) -> list[MeasuredLog]:
    """The logs an index lists, with its ``trajectory`` and ``kp`` where a log states none (checked where it does)."""
    import dataclasses

    logs = []
    for i, row in enumerate(rows, start=2):
        f = folder / row["file"]
        if not f.is_file():
            raise UsageError(f"{index}:{i}: file={row['file']!r} is not in {str(folder)!r}")
        lg = read_log(f)
        kp = row.get("kp") or None
        if kp is not None:
            kp = _number(f"{index}:{i}", "kp", _float(index, i, kp))
            if lg.kp is not None and not math.isclose(lg.kp, kp, rel_tol=1e-9):
                raise UsageError(f"{index}:{i}: kp={kp:g} but {lg.source} states kp={lg.kp:g}")
        traj = row.get("trajectory") or None
        logs.append(dataclasses.replace(
            lg, kp=lg.kp if lg.kp is not None else kp,
            trajectory=lg.trajectory if lg.trajectory != lg.name or traj is None else traj,
        ))  # fmt: skip
    return logs


def _float(index: Path, line: int, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"{index}:{line}: kp={text!r} is not a number") from None


def _folder_logs(p: Path) -> list[MeasuredLog]:
    """A folder's logs: those its index lists, else every ``.json`` and ``.csv`` file in it."""
    files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in (".json", ".csv"))
    for f in files:
        if f.suffix.lower() == ".csv" and (rows := _index(f)) is not None:
            return _indexed(p, f, rows)
    if not files:
        raise UsageError(f"log folder {str(p)!r} holds no .json or .csv log")
    return [read_log(f) for f in files]


def read_logs(paths: Sequence[str | os.PathLike[str]]) -> list[MeasuredLog]:
    """The logs of files and folders, sorted by name.

    A folder gives its ``.json`` and ``.csv`` files, or, where one of its CSV files is an index (a header
    with a ``file`` column), the files that index lists; the index's ``trajectory`` and ``kp`` columns
    fill what a log does not state itself.

    Args:
        paths: log files and folders of logs.

    Raises:
        UsageError: a missing path, a folder without logs, two logs of one name, or a bad log.
    """
    logs: list[MeasuredLog] = []
    for item in paths:
        p = Path(item)
        if p.is_dir():
            logs += _folder_logs(p)
        elif p.exists():
            logs.append(read_log(p))
        else:
            raise UsageError(f"log {str(p)!r} does not exist; give a .json or .csv log or a folder of them")
    names = [lg.name for lg in logs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UsageError(f"two logs are named {twice[0]!r}; give each log its own name")
    return sorted(logs, key=lambda lg: lg.name)


def log_to_csv(log: MeasuredLog) -> str:
    """The log as a CSV log's text (:func:`read_log` reads it back to the same samples, to ``repr`` precision).

    The header names t, position, goal_position and torque_enable, then speed and input_volts where the log
    has them; a CSV states no kp, vin, mass or length (the bench gives them).
    """
    cols: list[tuple[str, np.ndarray]] = [("t", log.t), ("position", log.position), ("goal_position", log.goal),
                                          ("torque_enable", log.enable.astype(int))]  # fmt: skip
    if log.speed is not None:
        cols.append(("speed", log.speed))
    if log.volts is not None:
        cols.append(("input_volts", log.volts))
    lines = [",".join(name for name, _ in cols)]
    for i in range(log.t.size):
        lines.append(",".join(repr(int(c[i])) if name == "torque_enable" else repr(float(c[i])) for name, c in cols))
    return "\n".join(lines) + "\n"
