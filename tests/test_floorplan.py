"""The package's import graph follows its floor plan (CONTRIBUTING.md, "Where things go").

Every module of ``smc_mujoco`` stands on one floor; a module imports only from its own floor or the floors
below it, never a private name (``_x``) of another module, and no two floors import each other. The walk
reads each module's syntax tree, so imports inside functions count as much as those at the top, and
nothing of the package is imported to check it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = "smc_mujoco"
SOURCE = Path(__file__).resolve().parents[1] / PACKAGE

#: The floors, lowest first.
FLOORS = ("root", "servo", "theory", "sim", "studies", "outputs", "commands", "cli")
#: The root infrastructure: modules at the package's top that every floor may use.
ROOT_MODULES = ("errors", "interrupts", "printed", "files", "progress")
#: The modules at the package's top that stand on the highest floor: the command line.
TOP_MODULES = ("cli", "__main__")


@dataclass(frozen=True)
class Import:
    """One imported name: ``importer`` takes ``name`` (None for ``import x``) from module ``imported``.

    Attributes:
        importer: dotted name of the importing module.
        imported: dotted name of the module the name comes from (a module of the package).
        name: the name taken (``from imported import name``), or None where the module itself is imported.
        line: the import's line in the importer's file (1-based).
    """

    importer: str
    imported: str
    name: str | None
    line: int


def floor_of(module: str, package: str = PACKAGE) -> str:
    """The floor ``module`` stands on.

    Args:
        module: a dotted module name of the package (``smc_mujoco.sim.ode``).
        package: the package's name.

    Raises:
        LookupError: the module stands on no floor (a new module at the package's top that is neither
            root infrastructure nor the command line).
    """
    parts = module.split(".")
    if parts[0] != package:
        raise LookupError(f"{module} is not a module of {package}")
    if len(parts) == 1:  # its public names load on first use: an import of one counts as its defining module's
        return FLOORS[0]
    if parts[1] in FLOORS[1:-1]:
        return parts[1]
    if len(parts) == 2 and parts[1] in ROOT_MODULES:
        return FLOORS[0]
    if len(parts) == 2 and parts[1] in TOP_MODULES:
        return FLOORS[-1]
    raise LookupError(f"{module} stands on no floor: add it to ROOT_MODULES or TOP_MODULES, or move it into a floor")


def modules_in(source: Path, package: str = PACKAGE) -> dict[str, Path]:
    """Every module under ``source`` (the package's folder): dotted name -> file."""
    modules = {}
    for path in sorted(source.rglob("*.py")):
        parts = [package, *path.relative_to(source).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def _base_of(node: ast.ImportFrom, importer: str, is_package: bool) -> str:
    """The dotted module a ``from ... import`` names, its relative dots resolved against ``importer``."""
    if node.level == 0:
        return node.module or ""
    anchor = importer.split(".") if is_package else importer.split(".")[:-1]
    anchor = anchor[: len(anchor) - (node.level - 1)]
    return ".".join([*anchor, node.module] if node.module else anchor)


def lazy_names(source: Path) -> dict[str, str]:
    """The package's public names that load on first use: name -> dotted module (``_API`` of its ``__init__``)."""
    tree = ast.parse((source / "__init__.py").read_text(encoding="utf-8"))
    for node in tree.body:
        target = node.target if isinstance(node, ast.AnnAssign) else None
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
        if isinstance(target, ast.Name) and target.id == "_API" and node.value is not None:
            return ast.literal_eval(node.value)
    return {}


def imports_in(
    module: str, path: Path, modules: Iterable[str], package: str = PACKAGE, lazy: dict[str, str] | None = None
) -> list[Import]:
    """The package's modules that ``module`` imports, anywhere in its file (in functions too).

    Args:
        module: the importer's dotted name.
        path: the importer's file.
        modules: every dotted module name of the package (to tell ``from pkg import submodule`` from
            ``from module import name``).
        package: the package's name.
        lazy: the package's public names that load on first use (:func:`lazy_names`): ``from package import
            name`` counts as an import of the module that defines ``name``.
    """
    known, lazy = set(modules), lazy or {}
    is_package = path.name == "__init__.py"
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == package:
                    found.append(Import(module, alias.name, None, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            base = _base_of(node, module, is_package)
            if base.split(".")[0] != package:
                continue
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                if submodule in known:
                    found.append(Import(module, submodule, None, node.lineno))
                elif base == package and alias.name in lazy:
                    found.append(Import(module, lazy[alias.name], alias.name, node.lineno))
                else:
                    found.append(Import(module, base, None if alias.name == "*" else alias.name, node.lineno))
    return found


def package_imports(source: Path = SOURCE, package: str = PACKAGE) -> list[Import]:
    """Every import of one of the package's modules by another, over the whole package under ``source``."""
    modules, lazy = modules_in(source, package), lazy_names(source)
    return [imp for module, path in modules.items() for imp in imports_in(module, path, modules, package, lazy)]


def _where(imp: Import) -> str:
    return f"{imp.importer}:{imp.line}"


def upward_imports(imports: Iterable[Import], package: str = PACKAGE) -> list[str]:
    """One line per import of a higher floor: the importer, the imported module and both floors."""
    found = []
    for imp in imports:
        low, high = floor_of(imp.importer, package), floor_of(imp.imported, package)
        if FLOORS.index(high) > FLOORS.index(low):
            found.append(f"{_where(imp)} (floor {low}) imports {imp.imported} (floor {high}), a higher floor")
    return list(dict.fromkeys(found))  # one line for `from x import a, b`


def private_imports(imports: Iterable[Import], package: str = PACKAGE) -> list[str]:
    """One line per private name (``_x``, not a dunder) that a module takes from another module."""
    found = []
    for imp in imports:
        name = imp.name if imp.name is not None else imp.imported.rsplit(".", 1)[-1]
        dunder = name.startswith("__") and name.endswith("__")
        if name.startswith("_") and not dunder and imp.importer != imp.imported:
            found.append(
                f"{_where(imp)} (floor {floor_of(imp.importer, package)}) imports the private name {name} "
                f"of {imp.imported} (floor {floor_of(imp.imported, package)})"
            )
    return found


def floor_cycles(imports: Iterable[Import], package: str = PACKAGE) -> list[str]:
    """One line per set of floors that import each other (directly or through other floors).

    Each line names the floors of the cycle, lowest first, and the imports that point up inside it (one per
    pair of floors): removing those breaks the cycle.
    """
    edges: dict[tuple[str, str], Import] = {}
    for imp in imports:
        low, high = floor_of(imp.importer, package), floor_of(imp.imported, package)
        if low != high:
            edges.setdefault((low, high), imp)
    reach = {floor: {floor} for floor in FLOORS}
    changed = True
    while changed:  # transitive closure over at most 8 floors
        changed = False
        for a, b in edges:
            for floor in FLOORS:
                if a in reach[floor] and b not in reach[floor]:
                    reach[floor].add(b)
                    changed = True
    found, seen = [], set()
    for floor in FLOORS:
        cycle = tuple(other for other in FLOORS if other in reach[floor] and floor in reach[other])
        if len(cycle) < 2 or cycle in seen:
            continue
        seen.add(cycle)
        up = [
            f"{_where(imp)} (floor {a}) imports {imp.imported} (floor {b})"
            for (a, b), imp in edges.items()
            if a in cycle and b in cycle and FLOORS.index(b) > FLOORS.index(a)
        ]
        found.append(f"floors {', '.join(cycle)} form a cycle; the imports that point up in it: {'; '.join(up)}")
    return found


def _report(found: list[str]) -> str:
    return f"{len(found)} import(s) against the floor plan (CONTRIBUTING.md, 'Where things go'):\n" + "\n".join(found)


@pytest.fixture(scope="module")
def imports():
    return package_imports()


def test_every_module_stands_on_a_floor(imports):
    floors = {module: floor_of(module) for module in modules_in(SOURCE)}
    assert set(floors.values()) == set(FLOORS)
    assert len(imports) > 100  # the walk found the package's imports, not an empty tree


def test_no_module_imports_a_higher_floor(imports):
    found = upward_imports(imports)
    assert not found, _report(found)


def test_no_module_imports_another_modules_private_name(imports):
    found = private_imports(imports)
    assert not found, _report(found)


def test_no_two_floors_import_each_other(imports):
    found = floor_cycles(imports)
    assert not found, _report(found)


# --- each check fails where it should: a synthetic package with one offence each ---


def _write(root: Path, files: dict[str, str]) -> Path:
    source = root / PACKAGE
    for name, text in files.items():
        path = source / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    for folder in {path.parent for path in source.rglob("*.py")} | {source}:
        (folder / "__init__.py").touch()
    return source


def test_an_upward_import_is_named_with_both_floors(tmp_path):
    source = _write(
        tmp_path,
        {
            "servo/plant.py": "from smc_mujoco.sim.engine import run\n",
            "theory/sets.py": "def f():\n    from ..outputs import figures\n",  # relative, inside a function
            "sim/engine.py": "import smc_mujoco.servo.plant\nrun = 1\n",  # downward: allowed
            "outputs/figures.py": "",
        },
    )
    found = upward_imports(package_imports(source))
    assert found == [
        "smc_mujoco.servo.plant:1 (floor servo) imports smc_mujoco.sim.engine (floor sim), a higher floor",
        "smc_mujoco.theory.sets:2 (floor theory) imports smc_mujoco.outputs.figures (floor outputs), a higher floor",
    ]
    with pytest.raises(AssertionError, match=r"servo\.plant:1 \(floor servo\) imports smc_mujoco\.sim\.engine"):
        assert not found, _report(found)


def test_a_private_name_across_modules_is_named(tmp_path):
    source = _write(
        tmp_path,
        {
            "servo/plant.py": "_GAIN = 2\n\ndef _step():\n    return __name__\n",
            "servo/drive.py": "from .plant import _step, __name__ as plant_name\n",  # a dunder is not private
            "sim/engine.py": "def run():\n    from smc_mujoco.servo.plant import _GAIN\n    return _GAIN\n",
            "sim/_kernels.py": "",
            "sim/batch.py": "from smc_mujoco.sim import _kernels\n",  # a private module counts as well
        },
    )
    found = private_imports(package_imports(source))
    assert found == [
        "smc_mujoco.servo.drive:1 (floor servo) imports the private name _step of smc_mujoco.servo.plant (floor servo)",
        "smc_mujoco.sim.batch:1 (floor sim) imports the private name _kernels of smc_mujoco.sim._kernels (floor sim)",
        "smc_mujoco.sim.engine:2 (floor sim) imports the private name _GAIN of smc_mujoco.servo.plant (floor servo)",
    ]


def test_a_cycle_between_floors_is_named(tmp_path):
    source = _write(
        tmp_path,
        {
            "theory/sets.py": "from smc_mujoco.sim.trajectory import Trajectory\n",
            "sim/trajectory.py": "Trajectory = object\n",
            "sim/experiment.py": "from smc_mujoco.theory import sets\n",
            "studies/paper.py": "from smc_mujoco.sim import experiment\n",  # no way back: not in the cycle
        },
    )
    found = floor_cycles(package_imports(source))
    assert found == [
        "floors theory, sim form a cycle; the imports that point up in it: smc_mujoco.theory.sets:1 (floor theory) "
        "imports smc_mujoco.sim.trajectory (floor sim)"
    ]
    downward = [imp for imp in package_imports(source) if imp.importer != "smc_mujoco.theory.sets"]
    assert floor_cycles(downward) == []  # without the upward import, no cycle


def test_the_public_api_counts_as_the_module_that_defines_a_name(tmp_path):
    source = _write(
        tmp_path,
        {
            "__init__.py": '_API: dict[str, str] = {"simulate": "smc_mujoco.sim.engines"}\n',
            "sim/engines.py": "def simulate():\n    pass\n",
            "servo/plant.py": "from smc_mujoco import __version__, simulate\n",
        },
    )
    assert upward_imports(package_imports(source)) == [
        "smc_mujoco.servo.plant:1 (floor servo) imports smc_mujoco.sim.engines (floor sim), a higher floor"
    ]


def test_a_module_on_no_floor_is_refused():
    assert floor_of("smc_mujoco.files") == "root"
    assert floor_of("smc_mujoco.sim.mujoco.engine") == "sim"
    assert floor_of("smc_mujoco.cli") == floor_of("smc_mujoco.__main__") == "cli"
    with pytest.raises(LookupError, match=r"smc_mujoco\.helpers stands on no floor"):
        floor_of("smc_mujoco.helpers")
