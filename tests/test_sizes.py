"""Function length: ruff counts statements (PLR0915), not lines, so the 80-line span is checked here.

A function's span is its ``def`` line to its last line, docstring and comments included (as the
project's before-stop check counts it). The exceptions are CONTRIBUTING.md's.
"""

from __future__ import annotations

import ast
from pathlib import Path

import smc_mujoco

MAX_LINES = 80
#: (module path under the package, function): the numba kernels allowed past the limit, with the reason.
EXCEPTIONS = {
    ("sim/ode_kernel.py", "block"): "the ODE engine's numba kernel: one step loop, stage by stage over the plants",
    ("sim/ode_kernel.py", "block_one"): "the same step loop for one plant in scalars: one body is its speed",
}


def _spans(root: Path) -> list[tuple[str, str, int]]:
    out = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                out.append((path.relative_to(root).as_posix(), node.name, node.end_lineno - node.lineno + 1))
    return out


def test_no_function_is_longer_than_80_lines():
    root = Path(smc_mujoco.__file__).parent
    long = [f"{mod}:{name} ({n} lines)" for mod, name, n in _spans(root)
            if n > MAX_LINES and (mod, name) not in EXCEPTIONS]  # fmt: skip
    assert not long, f"functions over {MAX_LINES} lines (split them into named steps): {long}"

