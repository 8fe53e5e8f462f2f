"""What the store keeps about an algorithm version next to its results, so that listing, summaries and
reports never depend on what happens to be installed when they are read.

:class:`AlgorithmInfo` is the one place that answers "how is it labelled", "in which order are its
parameters", "which unit and scale", "is a variant 6D, so tuned and reported on inclination".
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from broadbench.algorithms.spec import Algorithm, Dims, Param
from broadbench.metrics import Metric

Kind = Literal["builtin", "adapter", "plugin"]


def kind_of(algo: Algorithm) -> Kind:
    """broadbench's own algorithm, an adapter of a third-party library, or a user's plugin."""
    module = getattr(algo.estimator, "__module__", "") or ""
    if algo.runs_in == "plugin" or not module.startswith("broadbench."):
        return "plugin"
    return "adapter" if ".adapters" in module else "builtin"


@dataclass(frozen=True)
class AlgorithmInfo:
    """The metadata of one algorithm version as stored with its results.

    ``recorded`` is False when the store has no metadata for it (a store written before the store kept
    it, by an algorithm not installed here): then it is inferred from the stored rows (variants and
    parameter names; 9D, no units) and says so.
    """

    name: str
    version: str
    description: str = ""
    kind: Kind = "plugin"
    variants: tuple[str, ...] = ("default",)
    variant_dims: Mapping[str, Dims] = field(default_factory=dict)
    params: tuple[Param, ...] = ()
    slow: bool = False
    recorded: bool = True

    @classmethod
    def of(cls, algo: Algorithm) -> AlgorithmInfo:
        return cls(
            algo.name,
            algo.version,
            algo.description,
            kind_of(algo),
            tuple(algo.variants),
            {v: algo.dims_of(v) for v in algo.variants},
            tuple(algo.params),
            algo.slow,
        )

    @property
    def default_variant(self) -> str:
        return self.variants[0]

    def dims_of(self, variant: str | None = None) -> Dims:
        return self.variant_dims.get(variant or self.default_variant, "9D")

    def heading_meaningless(self, variant: str | None = None) -> bool:
        """A 6D estimate starts from an arbitrary heading: its heading and total errors say nothing."""
        return self.dims_of(variant) == "6D"

    def tune_on(self, variant: str | None = None) -> Metric:
        """The metric TAGP, CV, CI and per-trial optima are chosen on: total as the paper tunes, inclination
        for a 6D variant. Search, summaries and reports all take it from here."""
        return Metric.INCLINATION if self.heading_meaningless(variant) else Metric.TOTAL

    def label(self, variant: str | None = None) -> str:
        """How every table and figure names it: ``madgwick@xio`` when it has several variants, else ``triad``."""
        return self.name if len(self.variants) == 1 else f"{self.name}@{variant or self.default_variant}"

    def param(self, name: str) -> Param | None:
        return next((p for p in self.params if p.name == name), None)

    def ordered(self, setting: dict[str, float]) -> dict[str, float]:
        """A setting with its parameters in the declared order (unknown names last, sorted)."""
        names = [p.name for p in self.params if p.name in setting]
        return {k: setting[k] for k in names + sorted(set(setting) - set(names))}

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "version": self.version,
            "description": self.description,
            "kind": self.kind,
            "variants": [{"name": v, "dims": self.dims_of(v), "label": self.label(v)} for v in self.variants],
            "params": [p.to_json() for p in self.params],
            "slow": self.slow,
            "recorded": self.recorded,
        }

    @classmethod
    def from_json(cls, doc: dict) -> AlgorithmInfo:
        params = tuple(
            Param(
                p["name"],
                p["default"],
                p["unit"],
                tuple(p["bounds"]),
                p["scale"],
                tuple(p["paper_grid"]) if p.get("paper_grid") else None,
                p.get("doc", ""),
            )
            for p in doc["params"]
        )
        return cls(
            doc["name"],
            doc["version"],
            doc["description"],
            doc["kind"],
            tuple(v["name"] for v in doc["variants"]),
            {v["name"]: v["dims"] for v in doc["variants"]},
            params,
            bool(doc["slow"]),
            bool(doc.get("recorded", True)),
        )

    def dumps(self) -> str:
        # json writes ±inf bounds as Infinity, which json.loads reads back.
        return json.dumps(self.to_json(), sort_keys=True)


def inferred(name: str, version: str, variants: list[str], param_names: list[str]) -> AlgorithmInfo:
    """What stored rows alone say about an algorithm whose metadata the store lacks."""
    params = tuple(Param(n, 0.0, bounds=(float("-inf"), float("inf"))) for n in sorted(param_names))
    return AlgorithmInfo(name, version, variants=tuple(variants), params=params, recorded=False)
