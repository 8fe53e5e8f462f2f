"""Orientation estimation algorithms behind one registry.

``get(name).estimate(trial, variant=..., **params)`` returns (N, 4) sensor-to-ENU quaternions.
"""

from broadbench.algorithms.numba_plugin import numba_filter
from broadbench.algorithms.plugins import algorithm
from broadbench.algorithms.registry import algorithm_names, catalog, get, register
from broadbench.algorithms.spec import Algorithm, Param

# Importing registers the built-in algorithms; the adapters of other packages register on the first
# name the registry does not hold (see registry._ensure_registered).
# isort: off
from broadbench.algorithms import baselines as _baselines  # noqa: F401  (registration side effect)
from broadbench.algorithms import kalman as _kalman  # noqa: F401  (registration side effect)
from broadbench.algorithms import fusion as _fusion  # noqa: F401  (registration side effect)
from broadbench.algorithms import complementary as _complementary  # noqa: F401  (registration side effect)
# isort: on

__all__ = ["Algorithm", "Param", "algorithm", "algorithm_names", "catalog", "get", "numba_filter", "register"]
