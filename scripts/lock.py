"""The lock of tested versions: write ``constraints.txt``, or compare an environment with it.

``constraints.txt`` pins every package the project and its tests install, at the versions CI ran. The
README's commands and ``.ci/run`` install with ``pip install -c constraints.txt``, so a new user gets
what CI tested; ``pyproject.toml`` keeps its ranges for installing the package into one's own
environment.

Usage:
    python scripts/lock.py                 # a new venv, the project with [test] at the newest versions
                                           # the ranges allow, its `pip freeze` written to constraints.txt
    python scripts/lock.py --diff VENV     # each package whose version in VENV differs from the lock, by
                                           # name ("mujoco 4.2.0 (locked 4.1.0)"), and the ones the lock lacks

The lock is made on Linux x86_64 with Python 3.11 (the machines CI runs on); its first lines say with
which Python and platform it was made.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "constraints.txt"
#: The packages a newest-versions finding is about first: the ones whose releases changed results before.
WATCHED = ("mujoco", "mujoco-core", "numba", "llvmlite", "numpy", "rerun-sdk", "dask", "distributed", "python-flint")


def _name(requirement: str) -> str:
    """The normalised project name of a ``name==version`` line."""
    return requirement.split("==", 1)[0].strip().lower().replace("_", "-")


def read_pins(text: str) -> dict[str, str]:
    """``{name: version}`` of the ``name==version`` lines of a constraints file or of ``pip freeze``.

    Comments, blank lines, editable installs and direct references are skipped.
    """
    pins: dict[str, str] = {}
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" not in line or line.startswith("-") or " @ " in line:
            continue
        pins[_name(line)] = line.split("==", 1)[1].strip()
    return pins


def freeze(python: Path) -> dict[str, str]:
    """``pip freeze`` of the environment whose interpreter is ``python``: pip itself included (``.ci/run``
    upgrades it through the lock), the venv's own setuptools and wheel and the project left out (the build
    backend comes from ``[build-system]``, in pip's isolated build environment)."""
    out = subprocess.run(
        [str(python), "-m", "pip", "freeze", "--all", "--exclude-editable", "--disable-pip-version-check"],
        check=True, capture_output=True, text=True,
    ).stdout  # fmt: skip
    pins = read_pins(out)
    for name in ("smc-mujoco", "setuptools", "wheel"):
        pins.pop(name, None)
    return pins


def differences(locked: dict[str, str], got: dict[str, str]) -> list[str]:
    """One line per package whose version differs, the watched ones first; then those the lock lacks."""
    changed = [n for n in got if n in locked and got[n] != locked[n]]
    changed.sort(key=lambda n: (n not in WATCHED, n))
    lines = [f"{n} {got[n]} (locked {locked[n]})" for n in changed]
    lines += [f"{n} {got[n]} (not in the lock)" for n in sorted(set(got) - set(locked))]
    return lines


def write_lock(path: Path = LOCK) -> Path:
    """Install the project with its test extras into a new venv (no lock) and write its versions to ``path``."""
    with tempfile.TemporaryDirectory(prefix="smc-mujoco-lock-") as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        python = venv / "bin" / "python"
        pip = [str(python), "-m", "pip", "--disable-pip-version-check", "install", "--quiet"]
        subprocess.run([*pip, "--upgrade", "pip"], check=True)
        subprocess.run([*pip, "-e", f"{ROOT}[test]"], check=True)
        pins = freeze(python)
        version = subprocess.run([str(python), "-c", "import platform; print(platform.python_version())"],
                                 check=True, capture_output=True, text=True).stdout.strip()  # fmt: skip
    header = [
        "# The versions CI tested: pip install -c constraints.txt -e '.[test]'",
        f"# Made by `python scripts/lock.py` with Python {version} on {platform.system()} {platform.machine()}.",
        "# pyproject.toml keeps the ranges; regenerate this file when they change, then run .ci/run.",
    ]
    path.write_text("\n".join(header + [f"{n}=={v}" for n, v in sorted(pins.items())]) + "\n", encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--diff", metavar="VENV", help="compare the venv at VENV with the lock instead of writing it")
    ap.add_argument("--lock", default=str(LOCK), help="the constraints file (default: constraints.txt)")
    args = ap.parse_args(argv)
    lock = Path(args.lock)
    if args.diff is None:
        print(f"wrote {write_lock(lock)}")
        return 0
    python = Path(args.diff) / "bin" / "python"
    if not python.is_file():
        print(f"lock.py: --diff {args.diff!r} is not a virtual environment (no bin/python)", file=sys.stderr)
        return 2
    if not lock.is_file():
        print(f"lock.py: --lock {str(lock)!r} does not exist; run python scripts/lock.py", file=sys.stderr)
        return 2
    lines = differences(read_pins(lock.read_text(encoding="utf-8")), freeze(python))
    print("\n".join(lines) if lines else "the same versions as the lock")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
