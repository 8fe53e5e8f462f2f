"""What every algorithm declares: parameters (unit, default, bounds, scale, the paper's grid),
variants, capabilities (which sensors it fuses, whether its heading means anything), where it runs
and a version string that results are keyed on."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from broadbench.checks import check_estimate
from broadbench.errors import SelectionError

Dims = Literal["3D", "6D", "9D"]
RunsIn = Literal["rust", "python", "plugin"]


@dataclass(frozen=True)
class Param:
    name: str
    default: float
    unit: str = ""
    bounds: tuple[float, float] = (0.0, float("inf"))
    scale: Literal["linear", "log"] = "linear"
    paper_grid: tuple[float, ...] | None = None
    doc: str = ""

    def __post_init__(self):
        lo, hi = self.bounds
        if not lo <= self.default <= hi:
            raise SelectionError(f"parameter {self.name}: default {self.default} is outside its bounds [{lo}, {hi}]")
        if self.scale == "log" and lo <= 0:
            raise SelectionError(f"parameter {self.name}: a log-scale parameter needs a positive lower bound, got {lo}")

    def check(self, value: float) -> float:
        value = float(value)
        lo, hi = self.bounds
        if not (math.isfinite(value) and lo <= value <= hi):
            raise SelectionError(f"parameter {self.name}={value} is outside [{lo}, {hi}]")
        return value

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "default": self.default,
            "unit": self.unit,
            "bounds": list(self.bounds),
            "scale": self.scale,
            "paper_grid": list(self.paper_grid) if self.paper_grid else None,
            "doc": self.doc,
        }


@dataclass(frozen=True)
class Algorithm:
    """A registered orientation estimator.

    ``estimator(trial, variant, params) -> (N, 4)`` does the work; ``estimate`` checks names and
    values first so that a typo is an error, never a silently ignored setting, and checks the output
    so that a broken algorithm fails loudly instead of scoring a garbage trajectory.

    ``dims`` says what is fused: "9D" gyr+acc+mag, "6D" gyr+acc (heading relative to an arbitrary
    start, so heading and total errors are meaningless and reports show "—"), "3D" gyr only.
    ``variant_dims`` overrides it for single variants (e.g. VQF's 6D variant of a 9D filter).
    ``version`` changes whenever the numbers an algorithm produces may change; the results store
    keys on it.
    """

    name: str
    description: str
    estimator: Callable = field(repr=False)
    params: tuple[Param, ...] = ()
    variants: tuple[str, ...] = ("default",)
    uses_mag: bool = True
    runs_in: RunsIn = "python"
    version: str = "1"
    # Optional fused kernel: (trials, variant, settings: list[dict]) -> (S, T, 3) RMSE in rad,
    # computing every setting on every trial without materialising trajectories; it may also return
    # (rmse, {(setting, trial): reason}) to fail single cells.
    grid_kernel: Callable | None = field(default=None, repr=False)
    dims: Dims | None = None
    variant_dims: Mapping[str, Dims] = field(default_factory=dict)
    slow: bool = False
    source: str = ""
    # The estimator releases the GIL for its work (numba nogil code, C extensions such as vqf): the
    # engine may then run its cells on threads instead of processes.
    releases_gil: bool = False

    def __post_init__(self):
        if self.dims is None:
            object.__setattr__(self, "dims", "9D" if self.uses_mag else "6D")
        unknown = set(self.variant_dims) - set(self.variants)
        if unknown:
            raise SelectionError(f"algorithm '{self.name}': variant_dims names unknown variants {sorted(unknown)}")

    @property
    def default_variant(self) -> str:
        return self.variants[0]

    def dims_of(self, variant: str | None = None) -> Dims:
        dims = self.variant_dims.get(variant or self.default_variant, self.dims)
        assert dims is not None  # __post_init__ fills self.dims
        return dims

    def heading_meaningless(self, variant: str | None = None) -> bool:
        """True when the heading (and so the total) error says nothing about the algorithm: 6D
        estimates start from an arbitrary heading."""
        return self.dims_of(variant) == "6D"

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        known = ", ".join(p.name for p in self.params) or "none"
        raise SelectionError(f"algorithm '{self.name}' has no parameter '{name}'", hint=f"its parameters: {known}")

    def resolve(self, variant: str | None, params: dict[str, float]) -> tuple[str, dict[str, float]]:
        variant = variant or self.default_variant
        if variant not in self.variants:
            raise SelectionError(
                f"algorithm '{self.name}' has no variant '{variant}'", hint="its variants: " + ", ".join(self.variants)
            )
        values = {p.name: p.default for p in self.params}
        for k, v in params.items():
            values[k] = self.param(k).check(v)
        return variant, values

    def estimate(self, trial, variant: str | None = None, **params: float) -> np.ndarray:
        variant, values = self.resolve(variant, params)
        q = self.estimator(trial, variant, values)
        return check_estimate(q, trial, where=f"algorithm {self.name}:{variant}")

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "version": self.version,
            "runs_in": self.runs_in,
            "source": self.source,
            "slow": self.slow,
            "variants": [
                {"name": v, "dims": self.dims_of(v), "heading_meaningless": self.heading_meaningless(v)}
                for v in self.variants
            ],
            "params": [p.to_json() for p in self.params],
            "fused_grid_kernel": self.grid_kernel is not None,
            "releases_gil": self.releases_gil,
        }
