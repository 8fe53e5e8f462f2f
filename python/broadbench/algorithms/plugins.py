"""Users' own algorithms: a function ``estimate(trial, *, p1, p2) -> (N, 4)`` or a class whose
``update(gyr, acc, mag)`` returns the quaternion after each sample.

Three ways in, all ending in the same :class:`~broadbench.algorithms.spec.Algorithm`:

* the ``@algorithm(...)`` decorator, which registers when the module is imported;
* a reference ``package.module:name`` wherever an algorithm name is accepted (CLI included);
* the entry-point group ``broadbench.algorithms`` of an installed package
  (``[project.entry-points."broadbench.algorithms"] myfilter = "mypkg.filters:estimate"``).

Outputs are sensor-to-ENU quaternions ``[w, x, y, z]`` on the trial's SI units (see ``frames.py``).
Parameters are the arguments after the trial (keyword-only, as ``*, p1, p2``, or with defaults);
their defaults become the parameter defaults unless a :class:`Param` with the same name gives
bounds, scale and unit. The version the results store keys
on is the given one, else a hash of the plugin's source, so editing the code invalidates old results.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import os
import sys
from collections.abc import Callable, Iterable
from dataclasses import replace
from pathlib import Path

import numpy as np

from broadbench.algorithms.spec import Algorithm, Dims, Param
from broadbench.errors import SelectionError

ENTRY_POINT_GROUP = "broadbench.algorithms"
_ATTR = "__broadbench_algorithm__"
SLOW_RUN_S = 60.0
"""A pure-Python plugin's run estimated longer than this gets one note naming the fast routes."""
_noted: set[str] = set()


def algorithm(
    name: str | None = None,
    *,
    params: Iterable[Param] = (),
    variants: tuple[str, ...] = ("default",),
    dims: Dims = "9D",
    description: str = "",
    version: str | None = None,
    slow: bool | None = None,
    register: bool = True,
) -> Callable:
    """Decorator turning an estimate function or an ``update`` class into a registered algorithm.

    The decorated object is returned unchanged (still callable as before), with the
    :class:`Algorithm` attached as ``obj.__broadbench_algorithm__``.
    """

    def wrap(obj):
        algo = as_algorithm(
            obj,
            name or _default_name(obj),
            params=tuple(params),
            variants=variants,
            dims=dims,
            description=description,
            version=version,
            slow=slow,
        )
        setattr(obj, _ATTR, algo)
        if register:
            from broadbench.algorithms.registry import register as add

            add(algo)
        return obj

    return wrap


def _default_name(obj) -> str:
    return f"{obj.__module__}:{obj.__qualname__}"


def as_algorithm(
    obj,
    name: str,
    *,
    params: tuple[Param, ...] = (),
    variants: tuple[str, ...] = ("default",),
    dims: Dims = "9D",
    description: str = "",
    version: str | None = None,
    slow: bool | None = None,
) -> Algorithm:
    """Wraps an :class:`Algorithm`, a decorated object, a function or an ``update`` class."""
    if isinstance(obj, Algorithm):
        return obj
    if isinstance(getattr(obj, _ATTR, None), Algorithm):
        return getattr(obj, _ATTR)
    is_class = inspect.isclass(obj)
    if is_class and not callable(getattr(obj, "update", None)):
        raise SelectionError(f"plugin '{name}' is a class without an update(gyr, acc, mag) method")
    if not callable(obj):
        raise SelectionError(f"plugin '{name}' is a {type(obj).__name__}, not a function, class or Algorithm")
    target = obj.__init__ if is_class else obj
    specs = _param_specs(name, target, params, skip={"self", "rate", "q0", "variant"} if is_class else {"variant"})
    takes_variant = "variant" in inspect.signature(target).parameters
    estimator = _class_estimator(obj, takes_variant) if is_class else _function_estimator(obj, takes_variant)
    # Execution workers import the estimator's module to re-register the algorithm: point it at the user's.
    estimator.__module__ = obj.__module__
    doc = description or (inspect.getdoc(obj) or "").split("\n", 1)[0] or f"plugin {name}"
    return Algorithm(
        name,
        doc,
        estimator,
        params=specs,
        variants=tuple(variants),
        uses_mag=dims == "9D",
        runs_in="plugin",
        version=version or _source_version(obj),
        dims=dims,
        slow=is_class if slow is None else slow,
        source=_default_name(obj),
    )


def _param_specs(name: str, fn, given: tuple[Param, ...], skip: set[str]) -> tuple[Param, ...]:
    by_name = {p.name: p for p in given}
    signature = inspect.signature(fn)
    specs = []
    # Everything after the first argument (the trial, or self) that can be passed by keyword.
    for p in list(signature.parameters.values())[1:]:
        if p.kind not in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD) or p.name in skip:
            continue
        if p.name in by_name:
            specs.append(by_name.pop(p.name))
        elif p.default is inspect.Parameter.empty:
            raise SelectionError(
                f"plugin '{name}': parameter '{p.name}' has no default",
                hint=f"give it a default or pass params=[Param('{p.name}', default, ...)]",
            )
        else:
            specs.append(Param(p.name, float(p.default), bounds=(-np.inf, np.inf)))
    if by_name:
        raise SelectionError(
            f"plugin '{name}': Param(s) {sorted(by_name)} are not arguments of {getattr(fn, '__qualname__', fn)}",
            hint="declare them after '*' in the signature",
        )
    return tuple(specs)


def _function_estimator(fn, takes_variant: bool) -> Callable:
    def estimator(trial, variant: str, params: dict) -> np.ndarray:
        return fn(trial, variant=variant, **params) if takes_variant else fn(trial, **params)

    return estimator


def _class_estimator(cls, takes_variant: bool) -> Callable:
    accepts = inspect.signature(cls.__init__).parameters

    def estimator(trial, variant: str, params: dict) -> np.ndarray:
        kwargs = dict(params)
        if "rate" in accepts:
            kwargs["rate"] = trial.rate
        if "q0" in accepts:
            kwargs["q0"] = initial_orientation(trial)
        if takes_variant:
            kwargs["variant"] = variant
        filt = cls(**kwargs)
        out = np.empty((trial.n_samples, 4))
        for k in range(trial.n_samples):
            out[k] = filt.update(trial.gyr[k], trial.acc[k], trial.mag[k])
        return out

    return estimator


def initial_orientation(trial) -> np.ndarray:
    """The published runs' first-sample orientation (sensor-to-ENU), where the built-in Madgwick
    and Mahony start: a class plugin whose constructor takes ``q0`` gets it, numba plugins too."""
    from broadbench import _core

    if not trial.n_samples:
        return np.array([1.0, 0.0, 0.0, 0.0])
    ax, ay, az = (float(v) for v in trial.acc[0])
    mx, my, mz = (float(v) for v in trial.mag[0])
    return np.asarray(_core.initial_orientation((ax, ay, az), (mx, my, mz)), dtype=float)


def _source_version(obj) -> str:
    try:
        text = inspect.getsource(obj)
    except (OSError, TypeError):
        return "unversioned"
    return "src-" + hashlib.sha256(text.encode()).hexdigest()[:12]


def resolve_reference(reference: str, register: Callable[[Algorithm], Algorithm]) -> Algorithm:
    """Imports ``package.module:attribute`` and registers it under the reference (or its decorated name)."""
    module_name, _, attr = reference.rpartition(":")
    if not module_name or not attr:
        raise SelectionError(f"plugin reference '{reference}' is not module:attribute", hint="e.g. mymodule:estimate")
    module = _import_plugin_module(module_name)
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise SelectionError(f"plugin module '{module_name}' has no attribute '{attr}'")
        obj = getattr(obj, part)
    algo = as_algorithm(obj, reference)
    # Registered under the reference so that results are labelled as the user asked for them.
    return register(algo if algo.name == reference else replace(algo, name=reference))


def _import_plugin_module(module_name: str):
    """``package.module`` from the working directory or the installed packages, or ``path/file.py``.

    The ``broadbench`` console script does not have the working directory on ``sys.path`` (``python
    -m`` would), so it is added, as is a ``file.py``'s folder; the module then has a plain name,
    which process-pool and Dask workers (started from the same folder) import again."""
    if module_name.endswith(".py"):
        path = Path(module_name).resolve()
        if not path.is_file():
            raise SelectionError(f"plugin file '{module_name}' does not exist", hint="give path/to/file.py:function")
        folder, module_name = str(path.parent), path.stem
    else:
        folder, path = os.getcwd(), None
    if folder not in sys.path:
        sys.path.insert(0, folder)
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise SelectionError(
            f"plugin module '{module_name}' cannot be imported ({e})",
            hint="install it or run from the folder that holds it, or give path/to/file.py:function",
        ) from None
    except BaseException as e:
        if isinstance(e, KeyboardInterrupt):
            raise
        what = f"{type(e).__name__}: {' '.join(str(e).split())}"[:300]
        raise SelectionError(
            f"plugin module '{module_name}' failed while importing ({what})", hint="fix the module"
        ) from None
    if path is not None and Path(getattr(module, "__file__", "") or "").resolve() != path:
        raise SelectionError(
            f"plugin file '{path}' is shadowed by the module '{module_name}' at {module.__file__}",
            hint="rename the file",
        )
    return module


def load_entry_points(register: Callable[[Algorithm], Algorithm]) -> dict[str, str]:
    """Registers every entry point of the group; returns the ones that failed with their reason."""
    from importlib.metadata import entry_points

    broken = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            algo = as_algorithm(ep.load(), ep.name)
        except Exception as e:  # noqa: BLE001 - a broken third-party plugin must not take the registry down
            broken[ep.name] = f"{ep.value}: {type(e).__name__}: {e}"
            continue
        register(algo if algo.name == ep.name else replace(algo, name=ep.name))
    return broken


class SpeedNote:
    """Estimates a pure-Python plugin's run from its first cells (one per worker) and, when it would
    take longer than :data:`SLOW_RUN_S`, says so once per algorithm and process on stderr, naming the
    numba and C routes."""

    def __init__(self, algo: Algorithm, n_cells: int, workers: int):
        self.name, self.n_cells, self.workers = algo.name, n_cells, max(1, workers)
        self.active = algo.runs_in == "plugin" and algo.grid_kernel is None and algo.name not in _noted
        self.done, self.busy = 0, 0.0

    def add(self, runtimes_s: Iterable[float]) -> None:
        if not self.active:
            return
        for r in runtimes_s:
            self.done, self.busy = self.done + 1, self.busy + (r if np.isfinite(r) else 0.0)
        if self.done < min(self.workers, self.n_cells):
            return
        self.active = False
        estimate = self.busy / self.done * self.n_cells / min(self.workers, self.n_cells)
        if estimate > SLOW_RUN_S:
            _noted.add(self.name)
            print(
                f"note: {self.name} runs at Python speed ({self.busy / self.done:.1f} s per setting and trial): "
                f"these {self.n_cells} cells need about {_duration(estimate)} on {self.workers} worker(s). "
                "Written as a numba plugin (@numba_filter) or in C (broadbench search myfilter.c) the same "
                'filter runs in seconds: see "Your own filter, fast" in the docs (docs/own-filter.md).',
                file=sys.stderr,
            )


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
