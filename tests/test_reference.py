"""Madgwick ``xio`` reproduces the paper's published per-trial RMSE.

The reference file holds, per trial, the RMSE (total, heading, inclination) at the TAGP setting
β = 0.12 and each metric's minimum over the paper's grid β = 0.01…0.30. The tolerance is
0.01°: single precision alone moves the numbers by ~1e-3°, so 0.01° catches any change of
algorithm, initial state, frame or metric, all of which show up at 0.05° and more.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from broadbench.algorithms import get
from broadbench.algorithms.complementary import BETA_GRID
from broadbench.evaluation import evaluate_grid
from broadbench.metrics import METRICS, trial_rmse

TOL_DEG = 0.01


@pytest.fixture(scope="module")
def reference(data_dir):
    with open(data_dir / "reference" / "results_madgwick_average_rmse.json") as f:
        return json.load(f)


@pytest.fixture(scope="module")
def trials(dataset):
    return dataset.trials()


@pytest.fixture(scope="module")
def grid(trials):
    return evaluate_grid(trials, "madgwick", {"beta": list(BETA_GRID)}, variant="xio")


def _ref(reference, trials, key) -> np.ndarray:
    return np.array([[reference["trials"][t.name][key][m.key] for m in METRICS] for t in trials])


def test_reference_setting_is_the_papers_tagp(reference):
    assert reference["tagp_parameters"] == {"beta": 0.12}
    assert BETA_GRID[reference["tagp_parameter_ind"][0]] == 0.12


def test_every_present_trial_has_a_reference(reference, trials):
    assert trials and all(t.name in reference["trials"] for t in trials)


def test_tagp_setting_matches_published_rmse_per_trial(reference, trials, grid):
    got = grid.rmse_deg[BETA_GRID.index(0.12)]
    np.testing.assert_allclose(got, _ref(reference, trials, "tagp_parameters"), rtol=0, atol=TOL_DEG)


def test_minimum_over_beta_grid_matches_published_per_trial(reference, trials, grid):
    np.testing.assert_allclose(
        grid.rmse_deg.min(axis=0), _ref(reference, trials, "minimum_value"), rtol=0, atol=TOL_DEG
    )


def test_trajectory_path_matches_published_rmse(reference, trials):
    # estimate() → (N, 4) ENU → the foundation's metric: the path `broadbench eval` takes.
    algo = get("madgwick")
    got = np.array(
        [
            list(trial_rmse(algo.estimate(t, "xio", beta=0.12), t.opt_quat, t.movement).as_dict().values())
            for t in trials
        ]
    )
    np.testing.assert_allclose(got, _ref(reference, trials, "tagp_parameters"), rtol=0, atol=TOL_DEG)


def test_fixed_reference_changes_the_result(reference, trials):
    # The halved magnetic reference is part of what was published: the corrected one misses it.
    t = trials[0]
    r = trial_rmse(get("madgwick").estimate(t, "fixed", beta=0.12), t.opt_quat, t.movement)
    want = reference["trials"][t.name]["tagp_parameters"]["total_rmse_deg"]
    assert abs(r.total - want) > 10 * TOL_DEG
