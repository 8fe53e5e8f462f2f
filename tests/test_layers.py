"""The package's floors: a module imports only from its own floor or the floors below it.

Every import counts, including the lazy ones inside functions and those under ``TYPE_CHECKING``:
a lazy upward import is still a dependency, only a hidden one. The order is docs/development.md's
"Project layout": results flow up from the data to the CLI.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "broadbench"

FLOORS: list[tuple[str, ...]] = [
    # the package root (N_TRIALS_TOTAL), the Rust binding, user errors, the frame convention
    ("broadbench", "broadbench._core", "broadbench.errors", "broadbench.frames"),
    ("broadbench.checks",),  # array checks every boundary uses
    ("broadbench.readers",),  # named arrays out of HDF5/MAT/NPZ files
    ("broadbench.metrics",),  # the paper's error metrics
    ("broadbench.results",),  # the result model: EvalResult, GridResult, cell statuses
    ("broadbench.data",),  # trials and datasets
    ("broadbench.perturb",),  # controlled sensor faults: trials in, perturbed trials out
    ("broadbench.quality",),  # data checks
    ("broadbench.prep",),  # building a dataset from raw recordings
    ("broadbench.algorithms",),  # specs, registry, filters, adapters, plugins
    ("broadbench.evaluation",),  # scoring trajectories and grids in this process
    ("broadbench.store",),  # the results store
    ("broadbench.execution",),  # running missing cells: kernels, pools, Dask
    ("broadbench.search",),  # TAGP/ITOP, CV, optimiser, compare, leaderboard
    ("broadbench.reports",),  # figures, tables, report.html
    ("broadbench.cli", "broadbench.__main__"),  # the command line (and `python -m broadbench`)
]


def floor_of(module: str) -> int | None:
    """The floor of a module: the one of its longest declared prefix."""
    best, best_len = None, -1
    for level, names in enumerate(FLOORS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best_len:
                best, best_len = level, len(name)
    return best


def module_name(path: Path, root: Path = PACKAGE) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_module(name: str, root: Path = PACKAGE) -> bool:
    rel = Path(*name.split(".")[1:]) if "." in name else Path()
    base = root / rel
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file() or base.with_suffix(".pyi").is_file()


def imports_of(source: str, module: str, is_package: bool = False, root: Path = PACKAGE) -> list[tuple[int, str]]:
    """(line, imported module) of every ``broadbench`` import anywhere in ``source``.

    ``from X import y`` counts as importing ``X.y`` when that is a module of the package."""
    found = []
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                found.append((node.lineno, sub if is_module(sub, root) else target))
    return [(line, m) for line, m in found if m == "broadbench" or m.startswith("broadbench.")]


def upward_imports(source: str, module: str, is_package: bool = False, root: Path = PACKAGE) -> list[str]:
    """Every import of ``source`` that reaches a floor above ``module``'s, as readable lines."""
    own = floor_of(module)
    out = []
    for line, target in imports_of(source, module, is_package, root):
        level = floor_of(target)
        if level is None or own is None or level > own:
            out.append(f"{module}:{line} imports {target} (floor {level} > {own})")
    return out


def _modules() -> list[tuple[str, Path]]:
    return sorted((module_name(p), p) for p in PACKAGE.rglob("*.py"))


def test_every_module_has_a_floor():
    assert [m for m, _ in _modules() if floor_of(m) is None] == []


def test_no_module_imports_from_a_floor_above():
    violations = []
    for module, path in _modules():
        violations += upward_imports(path.read_text(encoding="utf-8"), module, path.name == "__init__.py")
    assert violations == []


@pytest.mark.parametrize(
    "module, source",
    [
        # the case that used to exist: the library reaching into the CLI for its progress bar
        ("broadbench.execution.engine", "from broadbench.cli.output import err_console\n"),
        # lazy, inside a function: still an upward import
        ("broadbench.algorithms.spec", "def f():\n    from broadbench.evaluation import evaluate_grid\n"),
        ("broadbench.metrics", "import broadbench.search.engine\n"),
        # from a package, a submodule: the submodule's floor counts
        ("broadbench.data.trial", "from broadbench import store\n"),
        # relative imports resolve against the module's package
        ("broadbench.data.trial", "from ..reports import build\n"),
    ],
)
def test_an_upward_import_is_caught(module, source):
    assert len(upward_imports(source, module)) == 1


@pytest.mark.parametrize(
    "module, source",
    [
        ("broadbench.evaluation", "from broadbench.algorithms import get\n"),  # downward
        ("broadbench.data.trial", "from broadbench.data import cache\n"),  # same floor
        ("broadbench.search.engine", "from broadbench import checks, errors\n"),
        ("broadbench.checks", "import numpy as np\n"),  # not ours
    ],
)
def test_a_downward_or_level_import_passes(module, source):
    assert upward_imports(source, module) == []
