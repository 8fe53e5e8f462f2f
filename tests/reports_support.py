"""Synthetic results for the report tests: grids with a known optimum and the summary that goes with them.

The summary is built here independently of the engine (plain argmin over the grid) so that report
tests do not depend on the search code they would otherwise share bugs with.
"""

from __future__ import annotations

import numpy as np

from broadbench.evaluation import GridResult, expand_grid
from broadbench.metrics import METRICS

GROUPS = {
    "all_trials": None,
    "undisturbed": ("01", "02", "03"),
    "fast": ("03",),
    "disturbed": ("04", "05"),
    "office_environment": (),
}
TRIALS = ("01_slow", "02_slow", "03_fast", "04_disturbed", "05_disturbed")


def bowl_grid(
    algorithm: str,
    grid: dict[str, list[float]] | list[dict[str, float]],
    centre: dict[str, float],
    scale: float = 1.0,
    seed: int = 0,
    variant: str = "default",
) -> GridResult:
    """RMSE = floor · (1 + ½ Σ ((p − c_t) / c)²) per trial and metric; each trial's optimum c_t lies
    near ``centre``, so ITOP < TAGP as on real data."""
    rng = np.random.default_rng(seed)
    settings = expand_grid(grid)
    n_t = len(TRIALS)
    floor = scale * rng.uniform(1.0, 4.0, size=(n_t, 3))
    floor[:, 0] = np.hypot(floor[:, 1], floor[:, 2])  # total ≥ each part, as for real error angles
    centres = {k: c * (1 + 0.3 * rng.normal(size=(n_t, 3))) for k, c in centre.items()}
    rmse = np.empty((len(settings), n_t, 3))
    for s, setting in enumerate(settings):
        d = sum(((v - centres[k]) / max(abs(centre[k]), 1e-3)) ** 2 for k, v in setting.items())
        rmse[s] = floor * (1 + 0.5 * d)
    return GridResult(algorithm, variant, settings, list(TRIALS), rmse)


def summary_of(grid: GridResult, n_total: int = 39) -> dict:
    mean = grid.rmse_deg.mean(axis=1)
    best = int(np.argmin(mean[:, 0]))
    keys = [m.key for m in METRICS]
    per_trial_best = np.argmin(grid.rmse_deg[:, :, 0], axis=0)
    itop = np.array([grid.rmse_deg[per_trial_best[t], t] for t in range(len(grid.trial_names))])

    def block(values):
        return dict(zip(keys, map(float, values), strict=True))

    groups = {}
    for g, members in GROUPS.items():
        idx = [i for i, n in enumerate(grid.trial_names) if members is None or n[:2] in members]
        if idx:
            groups[g] = {
                "tagp": block(grid.rmse_deg[best, idx].mean(axis=0)),
                "itop": block(itop[idx].mean(axis=0)),
                "n_trials": len(idx),
            }
        else:
            groups[g] = {"tagp": dict.fromkeys(keys), "itop": dict.fromkeys(keys), "n_trials": 0}
    tagp = block(mean[best])
    return {
        "algorithm": grid.algorithm,
        "variant": grid.variant,
        "n_trials": len(grid.trial_names),
        "n_trials_total": n_total,
        "tagp": {**tagp, "params": grid.settings[best]},
        "itop": block(itop.mean(axis=0)),
        "objectives": {
            m.value: {"params": grid.settings[int(np.argmin(mean[:, k]))], "value_deg": float(mean[:, k].min())}
            for k, m in enumerate(METRICS)
        },
        "groups": groups,
        "trials": {
            n: {
                "tagp": block(grid.rmse_deg[best, t]),
                "best_params": grid.settings[per_trial_best[t]],
                "best_total_rmse_deg": float(grid.rmse_deg[per_trial_best[t], t, 0]),
            }
            for t, n in enumerate(grid.trial_names)
        },
        "cv": {
            "loto_total_rmse_deg": tagp["total_rmse_deg"] * 1.05,
            "logo_total_rmse_deg": tagp["total_rmse_deg"] * 1.1,
        },
        "ci95_total_rmse_deg": [tagp["total_rmse_deg"] * 0.8, tagp["total_rmse_deg"] * 1.25],
    }


def synthetic_results():
    """Three algorithms: one parameter, two parameters, none."""
    from broadbench.reports.results import AlgorithmResult

    one = bowl_grid("madgwick", {"beta": list(np.round(np.arange(0.01, 0.301, 0.01), 2))}, {"beta": 0.12})
    two = bowl_grid(
        "mahony",
        {"Kp": list(np.round(np.arange(0.1, 2.01, 0.1), 2)), "Ki": list(np.round(np.arange(0, 0.0041, 0.0005), 4))},
        {"Kp": 0.7, "Ki": 0.0012},
        scale=1.4,
        seed=1,
    )
    none = bowl_grid("triad", {}, {}, scale=3.0, seed=2)
    return [AlgorithmResult(summary_of(g), g) for g in (one, two, none)]


STORE_TRIALS = "02,16,32"  # slow, fast, disturbed: every Figure 4 class, three groups of Figure 9 (in tests/data/broad)


STORE_SEARCHES = (
    ("madgwick", "xio", ["beta=0.02:0.3:0.02"]),  # one parameter: Figure 8 curve
    ("mahony", "xio", ["Kp=0.2:2:0.3", "Ki=0:0.003:0.001"]),  # two: Figure 8 map
    ("triad", None, None),
    ("strapdown", None, None),
)


def fill_store(path, dataset):
    """A real results store: the engine's searches of Madgwick, Mahony (Rust, coarse grids) and the baselines."""
    from broadbench.search import search
    from broadbench.store import ResultsStore

    store = ResultsStore(path)
    trials = dataset.trials(STORE_TRIALS)
    for algorithm, variant, grid in STORE_SEARCHES:
        search(
            trials,
            algorithm,
            variant,
            grid_items=grid,
            store=store,
            groups=dataset.groups,
            n_trials_total=dataset.n_total,
            n_bootstrap=200,
        )
    return store
