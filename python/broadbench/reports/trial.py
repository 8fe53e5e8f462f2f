"""``plot_trial``: e(t), e_h(t), e_i(t) of one algorithm setting on one trial, motion phases shaded.

Unlike the report this runs the algorithm: a time series is not something the store keeps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from broadbench.atomic import atomic_write
from broadbench.errors import DataError, SelectionError
from broadbench.metrics import Rmse, error_angles, trial_rmse
from broadbench.reports.build import FORMATS, safe_name
from broadbench.reports.figures import figure_trial_errors
from broadbench.reports.style import Palette, figure_style
from broadbench.store import AlgorithmInfo


@dataclass(frozen=True)
class TrialPlot:
    path: Path
    trial: str
    algorithm: str
    variant: str
    params: dict[str, float]
    rmse: Rmse

    def to_json(self) -> dict:
        return {
            "path": str(self.path),
            "trial": self.trial,
            "algorithm": self.algorithm,
            "variant": self.variant,
            "params": self.params,
            "rmse": self.rmse.as_dict(),
        }


def plot_trial(
    trial,
    algorithm: str,
    variant: str | None = None,
    params: dict[str, float] | None = None,
    out: str | Path | None = None,
) -> TrialPlot:
    """Runs ``algorithm`` on ``trial`` and writes the error plot to ``out`` (format from its suffix)."""
    from broadbench.algorithms import get

    algo = get(algorithm)
    variant, values = algo.resolve(variant, params or {})
    label = AlgorithmInfo.of(algo).label(variant)
    path = Path(out) if out else Path(f"{trial.name}_{safe_name(label)}.png")
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise SelectionError(
            f"unknown figure format '{path.suffix}'",
            where=str(path),
            hint="end the file name in " + ", ".join(f".{f}" for f in FORMATS),
        )
    q = algo.estimate(trial, variant, **values)
    fig = figure_trial_errors(
        trial,
        error_angles(q, trial.opt_quat),
        label,
        values,
        Palette([label])[label],
        six_d=algo.heading_meaningless(variant),
    )
    try:
        with figure_style():
            # The temporary name has no figure suffix: the format is given.
            atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt))
    except OSError as e:
        raise DataError(
            f"cannot write the figure ({e.strerror})", where=str(path), hint="give another -o FILE"
        ) from None
    return TrialPlot(path, trial.name, algorithm, variant, values, trial_rmse(q, trial.opt_quat, trial.movement))
