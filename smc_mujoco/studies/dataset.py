"""A Monte Carlo run on disk: one Parquet file per chunk of plants and a manifest of the run.

Layout of a dataset folder::

    _manifest.json          the run's settings and, per chunk done, its rows and the SHA-256 of its file
                            (rewritten atomically after each chunk)
    _lock                   while a run writes the folder: who (a second run on the folder is refused)
    chunk-000000.parquet    one row per run: plant, e0, metrics, set margins and verdicts, chunk and seed
    chunk-000001.parquet    ...

Each chunk file is written atomically (:func:`smc_mujoco.files.atomic_path`), so a file that
exists was complete when it was written; its schema metadata carry the run's settings and its chunk
index, so that a folder whose manifest was lost can be taken up again. :func:`resume_chunks` trusts
nothing on disk: a chunk the manifest lists must still have its rows and its hash, a chunk file the
manifest does not list (written after its last update) must read back whole with this run's settings;
any other is removed, said in one line, and run again. The names start with ``_`` or ``.`` for
everything that is not data, so ``pyarrow.dataset``, ``pandas.read_parquet(folder)`` and
``polars.read_parquet(folder + "/*.parquet")`` read the folder as one table.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.files import atomic_path, jsonable, write_text

MANIFEST = "_manifest.json"
#: The lock file of a folder being written (:func:`smc_mujoco.files.folder_lock`).
LOCK = "_lock"
#: Version of the layout and of the columns; format 1 (no rows and hashes) is still taken up, its chunks
#: verified by reading them.
FORMAT = 2
#: Keys of a chunk file's schema metadata.
META_SETTINGS, META_CHUNK = b"smc_mujoco.settings", b"smc_mujoco.chunk"


def chunk_path(folder: str | Path, k: int) -> Path:
    """The file of chunk ``k`` inside ``folder``."""
    return Path(folder) / f"chunk-{k:06d}.parquet"


def _settings_text(settings: dict[str, Any]) -> bytes:
    return json.dumps(jsonable(settings), sort_keys=True, allow_nan=False).encode()


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, hex.

    Args:
        path: the file.
    """
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_chunk(
    folder: str | Path, k: int, columns: dict[str, NDArray[Any]], settings: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Write one chunk's per-run columns (each (n_runs,)) as one Parquet file, atomically.

    Args:
        folder: the dataset folder.
        k: the chunk's index.
        columns: the chunk's columns.
        settings: the run's settings, kept in the file's metadata (with ``k``).

    Returns:
        the chunk's manifest record: ``{"rows": n_runs, "sha256": hex digest of the file}``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({name: pa.array(np.asarray(v)) for name, v in columns.items()})
    meta = {META_CHUNK: str(int(k)).encode()} | ({META_SETTINGS: _settings_text(settings)} if settings else {})
    table = table.replace_schema_metadata(meta)
    with atomic_path(chunk_path(folder, k)) as tmp:
        pq.write_table(table, tmp)
        record = {"rows": table.num_rows, "sha256": file_sha256(tmp)}  # the bytes that are renamed into place
    return record


def done_chunks(folder: str | Path) -> set[int]:
    """Indices of the chunks whose files are present (complete when written, since they are written atomically)."""
    out = set()
    for p in Path(folder).glob("chunk-*.parquet"):
        try:
            out.add(int(p.stem.split("-", 1)[1]))
        except ValueError:
            continue
    return out


def write_manifest(folder: str | Path, settings: dict[str, Any], chunks: dict[int, dict[str, Any]],
                   n_chunks: int) -> Path:  # fmt: skip
    """Write the manifest: format, settings, number of chunks, the chunks done and, per chunk, its rows and hash."""
    body = {
        "format": FORMAT, "settings": settings, "n_chunks": int(n_chunks), "done": sorted(int(k) for k in chunks),
        "chunks": {str(k): chunks[k] for k in sorted(chunks)},
    }  # fmt: skip
    return write_text(Path(folder) / MANIFEST, json.dumps(jsonable(body), indent=1, allow_nan=False) + "\n")


def read_manifest(folder: str | Path) -> dict[str, Any] | None:
    """The manifest of a dataset folder, None if it has none but holds chunk files; UsageError otherwise."""
    path = Path(folder) / MANIFEST
    if not Path(folder).is_dir():
        raise UsageError(f"--resume {str(folder)!r} is not a folder; give the --out folder of an earlier run")
    try:
        body = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        if done_chunks(folder):
            return None
        raise UsageError(f"--resume {str(folder)!r} is not a montecarlo dataset (no {MANIFEST} in it)") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise UsageError(f"--resume {str(folder)!r}: {MANIFEST} cannot be read ({exc})") from None
    if not (isinstance(body, dict) and body.get("format") in (1, FORMAT) and isinstance(body.get("settings"), dict)):
        raise UsageError(f"--resume {str(folder)!r}: {MANIFEST} is not of format 1 or {FORMAT}")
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
    if (p / MANIFEST).exists():
        raise UsageError(
            f"--out {str(folder)!r} already holds a montecarlo dataset; continue it with --resume {str(folder)} "
            "or choose another folder"
        )
    if p.is_dir() and done_chunks(p):
        raise UsageError(
            f"--out {str(folder)!r} holds {len(done_chunks(p))} chunk file(s) of a montecarlo dataset but no "
            f"{MANIFEST}; continue it with --resume {str(folder)} (the manifest is rebuilt from chunks made with "
            "the same settings) or choose another folder"
        )
    for part in (p, *p.parents):
        if part.exists() and not part.is_dir():
            raise UsageError(f"output folder {str(p)!r} cannot be created: {str(part)!r} is a file, not a folder")
    return p


def _chunk_problem(path: Path, k: int, rows: int, settings: bytes) -> str | None:
    """What is wrong with a chunk file the manifest does not vouch for (None: it reads back whole and is this
    run's chunk ``k`` of ``rows`` rows, made with ``settings`` where the file says)."""
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(path).metadata or {}
        got = pq.read_table(path).num_rows  # every page decoded: a damaged file fails here
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid and ArrowIOError are both
        return f"it cannot be read ({' '.join(str(exc).split())[:120]})"
    if got != rows:
        return f"it has {got} rows, the chunk has {rows}"
    if meta.get(META_CHUNK, str(k).encode()) != str(k).encode():
        return f"it holds chunk {meta[META_CHUNK].decode(errors='replace')}"
    if META_SETTINGS in meta and meta[META_SETTINGS] != settings:
        return "it was made with other settings"
    return None


def resume_chunks(folder: str | Path, settings: dict[str, Any], rows: dict[int, int]) -> dict[int, dict[str, Any]]:
    """The chunks of ``folder`` that are done and intact, as manifest records; every other chunk file is removed.

    A chunk listed in the manifest with its rows and SHA-256 is kept when its file still has that hash; a
    chunk file the manifest does not list, or lists without a hash (format 1), is kept when it reads back
    whole with this run's rows (and settings, where the file carries them). A folder without its manifest
    (lost) is taken up when every chunk file carries this run's settings. What is removed is said in one
    warning line, and those chunks are run again.

    Args:
        folder: the dataset folder (locked by the caller).
        settings: this command's settings (checked against the manifest's first).
        rows: chunk index -> its number of runs, for every chunk of the run.

    Raises:
        UsageError: a manifest of other settings, or a folder without a manifest whose chunks do not say that
            they were made with these settings.
    """
    body = read_manifest(folder)
    wanted = _settings_text(settings)
    if body is None:
        present = sorted(done_chunks(folder))
        foreign = [k for k in present if _made_with(chunk_path(folder, k)) != wanted]
        if foreign:
            said = _made_with(chunk_path(folder, foreign[0]))
            why = "was made with other settings" if said else "does not say which settings made it"
            raise UsageError(
                f"--resume {str(folder)!r} has no {MANIFEST}, and {len(foreign)} of its {len(present)} chunk file(s) "
                f"cannot be checked against this command's settings (chunk {foreign[0]} {why}); repeat the settings "
                f"that made them, or move them away and start again with --out {str(folder)}"
            )
        listed: dict[str, Any] = {}
        _warn(f"--resume {str(folder)!r} had no {MANIFEST}; it is rebuilt from its {len(present)} chunk file(s), "
              "each made with this command's settings")  # fmt: skip
    else:
        check_settings(folder, body["settings"], settings)
        listed = body.get("chunks", {}) if body.get("format") == FORMAT else {}
    kept: dict[int, dict[str, Any]] = {}
    bad: dict[int, str] = {}
    for k in sorted(done_chunks(folder) | {int(x) for x in listed}):
        path, record = chunk_path(folder, k), listed.get(str(k))
        if k not in rows:
            why = "it is not a chunk of this run"
        elif not path.is_file():
            why = "its file is missing"
        elif record is not None:
            why = _listed_problem(path, record, rows[k])
        else:
            why = _chunk_problem(path, k, rows[k], wanted)
        if why is None:
            kept[k] = record if record is not None else {"rows": rows[k], "sha256": file_sha256(path)}
        else:
            bad[k] = why
            path.unlink(missing_ok=True)
    if bad:
        first = min(bad)
        _warn(f"--resume {str(folder)!r}: {len(bad)} chunk(s) not as written ({', '.join(map(str, sorted(bad)[:6]))}"
              f"{', ...' if len(bad) > 6 else ''}; chunk {first}: {bad[first]}): removed, and run again")  # fmt: skip
    return kept


def _made_with(path: Path) -> bytes | None:
    """The settings a chunk file says it was made with (its schema metadata), None if it does not say."""
    import pyarrow.parquet as pq

    try:
        return (pq.read_schema(path).metadata or {}).get(META_SETTINGS)
    except (OSError, ValueError):
        return None


def _listed_problem(path: Path, record: dict[str, Any], rows: int) -> str | None:
    if record.get("rows") != rows:
        return f"the manifest gives it {record.get('rows')!r} rows, the chunk has {rows}"
    if file_sha256(path) != record.get("sha256"):
        return "its SHA-256 differs from the manifest's"
    return None


def _warn(text: str) -> None:
    print(f"smc-mujoco: warning: {text}", file=sys.stderr, flush=True)


def iter_chunks(folder: str | Path, columns: list[str] | None = None) -> Iterator[dict[str, NDArray[Any]]]:
    """The chunk files of ``folder`` in chunk order, each as ``{column: (n_runs,) array}``.

    Raises:
        UsageError: a chunk file that cannot be read (damaged after it was verified), naming it.
    """
    import pyarrow.parquet as pq

    for k in sorted(done_chunks(folder)):
        try:
            table = pq.read_table(chunk_path(folder, k), columns=columns)
        except (OSError, ValueError) as exc:
            raise UsageError(
                f"{chunk_path(folder, k)} cannot be read ({' '.join(str(exc).split())[:120]}); "
                f"--resume {str(folder)} runs it again"
            ) from None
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
