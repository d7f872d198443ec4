"""A Monte Carlo run on disk: one Parquet file per chunk of plants and a manifest of the run.

Layout of a dataset folder::

    _manifest.json          the run's settings and the chunks done (rewritten atomically after each chunk)
    chunk-000000.parquet    one row per run: plant, e0, metrics, set margins and verdicts, chunk and seed
    chunk-000001.parquet    ...

Each chunk file is written atomically (:func:`smc_mujoco.outputs.files.atomic_path`), so a file that
exists is complete: the chunks done are the chunk files present. The names start with ``_`` or
``.`` for everything that is not data, so ``pyarrow.dataset``, ``pandas.read_parquet(folder)`` and
``polars.read_parquet(folder + "/*.parquet")`` read the folder as one table.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.files import atomic_path, jsonable, write_text

MANIFEST = "_manifest.json"
#: Version of the layout and of the columns; a dataset of another version is not resumed.
FORMAT = 1


def chunk_path(folder: str | Path, k: int) -> Path:
    """The file of chunk ``k`` inside ``folder``."""
    return Path(folder) / f"chunk-{k:06d}.parquet"


def write_chunk(folder: str | Path, k: int, columns: dict[str, NDArray[Any]]) -> Path:
    """Write one chunk's per-run columns (each (n_runs,)) as one Parquet file, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({name: pa.array(np.asarray(v)) for name, v in columns.items()})
    path = chunk_path(folder, k)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def done_chunks(folder: str | Path) -> set[int]:
    """Indices of the chunks whose files are present (complete, since they are written atomically)."""
    out = set()
    for p in Path(folder).glob("chunk-*.parquet"):
        try:
            out.add(int(p.stem.split("-", 1)[1]))
        except ValueError:
            continue
    return out


def write_manifest(folder: str | Path, settings: dict[str, Any], done: set[int], n_chunks: int) -> Path:
    """Write the manifest: format, settings, number of chunks and the sorted chunks done."""
    body = {"format": FORMAT, "settings": settings, "n_chunks": int(n_chunks), "done": sorted(int(k) for k in done)}
    return write_text(Path(folder) / MANIFEST, json.dumps(jsonable(body), indent=1, allow_nan=False) + "\n")


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """The manifest of a dataset folder; UsageError if ``folder`` is not one."""
    path = Path(folder) / MANIFEST
    if not Path(folder).is_dir():
        raise UsageError(f"--resume {str(folder)!r} is not a folder; give the --out folder of an earlier run")
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"--resume {str(folder)!r} is not a montecarlo dataset (no {MANIFEST} in it)") from None
    except (OSError, ValueError) as exc:
        raise UsageError(f"--resume {str(folder)!r}: {MANIFEST} cannot be read ({exc})") from None
    if not isinstance(body, dict) or body.get("format") != FORMAT or not isinstance(body.get("settings"), dict):
        raise UsageError(f"--resume {str(folder)!r}: {MANIFEST} is not of format {FORMAT}")
    return body


def check_settings(folder: str | Path, stored: dict[str, Any], wanted: dict[str, Any]) -> None:
    """UsageError naming the first setting in which ``wanted`` (this command) differs from ``stored``."""
    wanted = jsonable(wanted)
    for key in sorted(set(stored) | set(wanted)):
        if stored.get(key) != wanted.get(key):
            raise UsageError(
                f"--resume {str(folder)!r} was started with {key}={stored.get(key)!r}, this command has "
                f"{key}={wanted.get(key)!r}; repeat the first command's settings or choose another --out"
            )


def check_out(folder: str | Path) -> Path:
    """``folder`` as the place of a new dataset (created later); UsageError if it holds one or cannot be a folder."""
    p = Path(folder)
    if (p / MANIFEST).exists() or (p.is_dir() and done_chunks(p)):
        raise UsageError(
            f"--out {str(folder)!r} already holds a montecarlo dataset; continue it with --resume {str(folder)} "
            "or choose another folder"
        )
    for part in (p, *p.parents):
        if part.exists() and not part.is_dir():
            raise UsageError(f"output folder {str(p)!r} cannot be created: {str(part)!r} is a file, not a folder")
    return p


def iter_chunks(folder: str | Path, columns: list[str] | None = None) -> Iterator[dict[str, NDArray[Any]]]:
    """The chunk files of ``folder`` in chunk order, each as ``{column: (n_runs,) array}``."""
    import pyarrow.parquet as pq

    for k in sorted(done_chunks(folder)):
        table = pq.read_table(chunk_path(folder, k), columns=columns)
        yield {name: _numpy(table.column(name)) for name in table.column_names}


def read_column(folder: str | Path, name: str) -> NDArray[Any]:
    """One column of the whole dataset, in chunk order, (n_runs,)."""
    parts = [c[name] for c in iter_chunks(folder, [name])]
    return np.concatenate(parts) if parts else np.empty(0)


def _numpy(col: Any) -> NDArray[Any]:
    arr = col.to_numpy()
    if arr.dtype == object:
        return np.asarray(arr, dtype=str)
    return arr
