"""Adapters for orientation filters of other packages.

Each converts at its boundary, in both directions, between broadbench's convention (SI units,
``[w, x, y, z]``, sensor-to-ENU; see ``frames.py``) and the library's own, and states that
library's convention in its module docstring; ``tests/test_adapters.py`` proves each conversion on
real trials. The libraries are optional (``pip install broadbench[adapters]``): adapters always
register, and running one whose library is missing is a one-line error saying what to install.
"""

from broadbench.algorithms.adapters import ahrs_filters, riann_nn, vqf_filters

__all__ = ["ahrs_filters", "riann_nn", "vqf_filters"]
