"""The algorithm registry.

Built-ins register on import. Users' algorithms come in three ways (see ``plugins.py``):
the ``@algorithm`` decorator (registers when its module is imported), a ``module:function``
reference given wherever an algorithm name is accepted, and the entry-point group
``broadbench.algorithms`` of installed packages (loaded on first lookup).
"""

from __future__ import annotations

from dataclasses import dataclass

from broadbench.algorithms.spec import Algorithm
from broadbench.errors import SelectionError

_REGISTRY: dict[str, Algorithm] = {}
# Entry points that failed to load: name -> one-line reason, shown by `broadbench algorithms`.
_BROKEN: dict[str, str] = {}
_rest_registered = False


def register(algorithm: Algorithm) -> Algorithm:
    _REGISTRY[algorithm.name] = algorithm
    return algorithm


def _ensure_registered() -> None:
    """Registers what is not imported with the package: the adapters of other packages (their version
    strings read installed package metadata, whose import alone is ~15 ms of every command's start-up),
    then the entry-point plugins, which may replace any of them."""
    global _rest_registered
    if not _rest_registered:
        _rest_registered = True
        earlier = dict(_REGISTRY)
        from broadbench.algorithms import adapters  # noqa: F401  (registration side effect)
        from broadbench.algorithms.plugins import load_entry_points

        _REGISTRY.update(earlier)  # a name registered since the package's import keeps its algorithm, as before

        _BROKEN.update(load_entry_points(register))


def get(name: str, *, load: bool = True) -> Algorithm:
    """A registered algorithm by name, a plugin by ``module:attribute`` reference, or a C plugin by
    path (``*.c``, ``*.cpp``, ``*.so``; see ``cplugin.py``). ``load=False`` (for names read from a
    results store or a report) never compiles or loads a C plugin that is not loaded already."""
    from broadbench.algorithms import cplugin

    if cplugin.is_reference(name):
        if load:
            return register(cplugin.resolve(name))
        if cplugin.canonical(name) in _REGISTRY:
            return _REGISTRY[cplugin.canonical(name)]
        raise SelectionError(f"C plugin '{name}' is not loaded (names from a store or report never load code)")
    if name in _REGISTRY:
        return _REGISTRY[name]
    if ":" in name:
        from broadbench.algorithms.plugins import resolve_reference

        return resolve_reference(name, register)
    _ensure_registered()
    try:
        return _REGISTRY[name]
    except KeyError:
        if name in _BROKEN:
            raise SelectionError(f"plugin algorithm '{name}' failed to load: {_BROKEN[name]}") from None
        raise SelectionError(
            f"unknown algorithm '{name}'",
            hint="known: "
            + ", ".join(algorithm_names())
            + " (see `broadbench algorithms`), or give a plugin as module:function",
        ) from None


def algorithm_names() -> list[str]:
    _ensure_registered()
    return sorted(_REGISTRY)


@dataclass(frozen=True)
class Catalog:
    """Everything the registry holds, plus the entry-point plugins that failed to load."""

    algorithms: list[Algorithm]
    broken: dict[str, str]

    def to_json(self) -> dict:
        return {"algorithms": [a.to_json() for a in self.algorithms], "broken_plugins": dict(self.broken)}


def catalog(names: list[str] | None = None) -> Catalog:
    """The registered algorithms (or the named ones, plugins by reference included)."""
    _ensure_registered()
    algorithms = [get(n) for n in names] if names else [_REGISTRY[n] for n in sorted(_REGISTRY)]
    return Catalog(algorithms, {} if names else dict(_BROKEN))
