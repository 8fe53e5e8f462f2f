"""Parameter grids: the ``--grid`` syntax and each algorithm's default grid.

``NAME=START:STOP:STEP`` (inclusive linear range), ``NAME=V1,V2,...`` (a list), ``NAME=V`` (one value)
and ``NAME=log:START:STOP:N`` (N log-spaced values from START to STOP inclusive). Range values are
rounded to 12 significant digits so that 0.01 + 11 * 0.01 is stored and reported as 0.12.
"""

from __future__ import annotations

import math

import numpy as np

from broadbench.algorithms.spec import Algorithm, Param
from broadbench.errors import SelectionError

_HINT = "use NAME=START:STOP:STEP, NAME=V1,V2,..., or NAME=log:START:STOP:N (e.g. beta=0.01:0.30:0.01)"
MAX_SETTINGS = 1_000_000


def _tidy(value: float) -> float:
    return float(f"{value:.12g}")


def linear_range(start: float, stop: float, step: float) -> list[float]:
    if not (step > 0 and stop >= start):
        raise ValueError("needs STEP > 0 and STOP >= START")
    n = math.floor((stop - start) / step + 1e-9) + 1
    return [_tidy(start + k * step) for k in range(n)]


def log_range(start: float, stop: float, n: int) -> list[float]:
    if not (start > 0 and stop >= start and n >= 1):
        raise ValueError("needs 0 < START <= STOP and N >= 1")
    return [_tidy(v) for v in np.geomspace(start, stop, n)]


def parse_grid_item(item: str) -> tuple[str, list[float]]:
    """One ``--grid`` argument → (parameter name, values)."""
    name, sep, spec = item.partition("=")
    name, spec = name.strip(), spec.strip().replace(" ", "")
    if not sep or not name or not spec:
        raise SelectionError(f"grid item '{item}' is not NAME=VALUES", hint=_HINT, argument="grid_items")
    try:
        if spec.startswith("log:"):
            parts = spec[4:].split(":")
            if len(parts) != 3:
                raise ValueError("log ranges have three fields")
            values = log_range(float(parts[0]), float(parts[1]), int(parts[2]))
        elif ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise ValueError("ranges have three fields")
            values = linear_range(*map(float, parts))
        else:
            values = [float(v) for v in spec.split(",")]
    except ValueError as e:
        raise SelectionError(f"grid item '{item}' cannot be read ({e})", hint=_HINT, argument="grid_items") from None
    if not all(math.isfinite(v) for v in values):
        raise SelectionError(f"grid item '{item}' has a non-finite value", hint=_HINT, argument="grid_items")
    return name, sorted(set(values))


def default_values(param: Param) -> list[float]:
    """The paper's grid where it has one, else a sensible sweep inside the bounds around the default."""
    if param.paper_grid:
        return [float(v) for v in param.paper_grid]
    lo, hi = param.bounds
    if param.scale == "log":
        # Two decades either side of the default, inside the bounds.
        centre = param.default if param.default > 0 else 1e-3
        return log_range(max(lo, centre / 100), min(hi, centre * 100), 9)
    if not math.isfinite(hi):
        hi = 2 * param.default if param.default > 0 else lo + 1.0
    return [_tidy(v) for v in np.linspace(lo, hi, 11)]


def resolve_grid(algorithm: Algorithm, items: list[str] | None = None) -> dict[str, list[float]]:
    """The grid to search: the given ``--grid`` items (other parameters stay at their defaults), or
    the default grid of every parameter. Every value is checked against the parameter's bounds."""
    if items:
        grid: dict[str, list[float]] = {}
        for item in items:
            name, values = parse_grid_item(item)
            param = algorithm.param(name)
            if name in grid:
                raise SelectionError(
                    f"the grid gives parameter '{name}' twice", hint="give each parameter once", argument="grid_items"
                )
            grid[name] = [param.check(v) for v in values]
    else:
        grid = {p.name: default_values(p) for p in algorithm.params}
    size = math.prod(len(v) for v in grid.values())
    if size > MAX_SETTINGS:
        raise SelectionError(
            f"the grid has {size} settings, more than {MAX_SETTINGS}",
            hint="use coarser steps, or a continuous search (optimize)",
            argument="grid_items",
        )
    return grid


def search_bounds(param: Param) -> tuple[float, float]:
    """Finite bounds for a continuous search: the parameter's bounds, clipped to the extent of its default grid."""
    lo, hi = param.bounds
    values = default_values(param)
    if not math.isfinite(hi):
        hi = max(values)
    if param.scale == "log" and lo <= 0:
        lo = min(v for v in values if v > 0)
    return float(lo), float(hi)
