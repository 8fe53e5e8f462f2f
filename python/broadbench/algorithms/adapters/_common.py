"""What every adapter needs: the library's installed version (part of the algorithm version, so
results are recomputed when the library changes) and a clear error when it is missing."""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version

from broadbench.errors import SelectionError


def library_version(distribution: str) -> str | None:
    try:
        return version(distribution)
    except PackageNotFoundError:
        return None


def adapter_version(distribution: str, revision: int) -> str:
    """``<dist>-<version>/adapter-<revision>``; bump ``revision`` when the conversion code changes."""
    return f"{distribution}-{library_version(distribution) or 'missing'}/adapter-{revision}"


def require(module: str, distribution: str):
    """Imports the library or says how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise SelectionError(
            f"this algorithm needs the Python package '{distribution}', which is not installed",
            hint=f"pip install {distribution}  (or pip install 'broadbench[adapters]')",
        ) from None
