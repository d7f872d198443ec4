"""The public API: every name is importable from the top level and every parameter is documented.

In the manner of python-control's docstring test: a public function (or a public dataclass) whose
parameters its docstring does not name fails here, so the API cannot drift from its documentation.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import subprocess
import sys

import pytest

import smc_mujoco


def _documented(doc: str, section: str) -> set[str]:
    """Names listed in a Google-style docstring section ("Args:" or "Attributes:")."""
    m = re.search(rf"^\s*{section}:\s*\n(.*?)(?:^\s*[A-Z][a-z]+:\s*$|\Z)", doc, flags=re.M | re.S)
    if not m:
        return set()
    names: set[str] = set()
    for group in re.findall(r"^\s{4,}\**(\w+(?:, \w+)*)(?:\s*\([^)]*\))?:", m.group(1), flags=re.M):
        names.update(group.split(", "))  # "x, v: ..." documents both
    return names


def _public_functions() -> list[tuple[str, object]]:
    out = []
    for name in smc_mujoco.__all__:
        obj = getattr(smc_mujoco, name)
        if inspect.isfunction(obj):
            out.append((name, obj))
    return out


def test_every_public_name_resolves_and_is_listed_once():
    names = smc_mujoco.__all__
    assert len(names) == len(set(names))
    for name in names:
        obj = getattr(smc_mujoco, name)
        assert obj is not None
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert obj.__name__ == name
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        _ = smc_mujoco.no_such_name


@pytest.mark.parametrize("name,fn", _public_functions(), ids=[n for n, _ in _public_functions()])
def test_public_function_documents_every_parameter(name, fn):
    doc = inspect.getdoc(fn) or ""
    assert doc, f"{name} has no docstring"
    params = [
        p.name
        for p in inspect.signature(fn).parameters.values()
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    documented = _documented(doc, "Args")
    missing = [p for p in params if p not in documented]
    assert not missing, f"{name}: parameters not documented under Args: {missing}"


@pytest.mark.parametrize(
    "name", [n for n in smc_mujoco.__all__ if dataclasses.is_dataclass(getattr(smc_mujoco, n))]
)
def test_public_dataclass_documents_every_field(name):
    cls = getattr(smc_mujoco, name)
    documented = _documented(inspect.getdoc(cls) or "", "Attributes")
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in documented]
    assert not missing, f"{name}: fields not documented under Attributes: {missing}"


def test_importing_the_package_loads_no_engine():
    code = "import sys, smc_mujoco; print(sorted(m for m in ('numba', 'mujoco') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_help_loads_neither_numba_nor_mujoco():
    code = (
        "import sys\n"
        "from smc_mujoco.cli import build_parser\n"
        "p = build_parser()\n"
        "for name in p._subparsers._group_actions[0].choices.values(): name.format_help()\n"
        "print(sorted(m for m in ('numba', 'mujoco') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
