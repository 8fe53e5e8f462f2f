"""Users' filters in C (or C++ with ``extern "C"``) through broadbench's plugin ABI.

The ABI is the header shipped next to this module, ``broadbench_plugin.h`` (``header_path()``): a
state buffer the plugin sizes, a parameter vector it declares (names, defaults, bounds, units,
grids), ``broadbench_init`` from the first sample and ``broadbench_step`` per sample writing the
sensor-to-ENU quaternion, in float32 or float64. ``broadbench eval myfilter.c`` (any algorithm
name ending in ``.c``, ``.cc``, ``.cpp``, ``.cxx`` or ``.so``) compiles the source with the system
compiler (``$CC``, else ``cc``; ``$CXX``, else ``c++`` for C++) into the user cache directory, keyed
by the source's hash, the header, the compiler and the flags, or loads a prebuilt shared library.

Default flags: :data:`DEFAULT_CFLAGS` — optimised (``-O3``), but without FMA contraction, fast math or
``-march=native``, so that the C arithmetic rounds exactly as written (x-io's filters then reproduce the built-in
``xio`` variants bit for bit). ``--cflags`` / ``$BROADBENCH_CFLAGS`` replace them.

The Rust core calls the two functions (their addresses, read here with ``ctypes``) inside its fused
grid: rayon over settings × trials, the error metric accumulated per sample (the built-in kernels'
float64 lane form, within 5e-11 relative of the exact metric ``estimate`` trajectories are scored
with), no trajectory written, the GIL released. Each kernel call runs in a forked child process so
that a plugin that crashes (a segfault) fails its cells with the signal as the reason instead of
ending the run; a crash on several trials is retried trial by trial, so only the trials it crashes
on fail.

Loading a library runs its code with the user's permissions, exactly as importing a Python plugin
does. Plugins are only ever loaded from a name the user gave (``get(name)`` from the command line
or the API); names read back from a results store or a report never load code
(``registry.get(name, load=False)``).

The version results are stored under is ``c<ABI>-<key>``: the source hash with compiler and flags
(a prebuilt library: its file hash), so editing the file, or changing flags, recomputes.
"""

from __future__ import annotations

import ctypes
import faulthandler
import hashlib
import os
import pickle
import re
import shlex
import shutil
import signal
import subprocess
import tempfile
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from broadbench import _core
from broadbench.algorithms.spec import Algorithm, Param
from broadbench.errors import SelectionError

ABI_VERSION = _core.PLUGIN_ABI_VERSION
MAX_PARAMS = _core.PLUGIN_MAX_PARAMS
C_SUFFIXES = (".c",)
CXX_SUFFIXES = (".cc", ".cpp", ".cxx")
LIBRARY_SUFFIXES = (".so",)
DEFAULT_CFLAGS = "-O3 -ffp-contract=off -fno-math-errno"
CFLAGS_ENV = "BROADBENCH_CFLAGS"
BB_PARAM_LOG = 1

_cflags_override: str | None = None
_lock = threading.Lock()
# Loaded plugins by (resolved path, size, mtime, flags, compiler): an edited file is a new key.
_LOADED: dict[tuple, CPlugin] = {}


def header_path() -> Path:
    """The ABI header (``#include "broadbench_plugin.h"``; broadbench adds its folder to ``-I``)."""
    return Path(__file__).with_name("broadbench_plugin.h")


def is_reference(name: str) -> bool:
    """Whether an algorithm name is a C/C++ source or a shared library."""
    return name.endswith(C_SUFFIXES + CXX_SUFFIXES + LIBRARY_SUFFIXES)


def set_cflags(flags: str | None) -> None:
    """Compiler flags for sources compiled from now on (``None``: ``$BROADBENCH_CFLAGS``, else the default)."""
    global _cflags_override
    _cflags_override = flags


def cflags() -> str:
    return _cflags_override if _cflags_override is not None else os.environ.get(CFLAGS_ENV, DEFAULT_CFLAGS)


def cache_dir() -> Path:
    """``plugins/`` of the user cache directory (``$BROADBENCH_CACHE/plugins`` when that is set)."""
    value = os.environ.get("BROADBENCH_CACHE")
    if value == "off":
        return Path(tempfile.gettempdir()) / f"broadbench-plugins-{os.getuid()}"
    if value:
        return Path(value) / "plugins"
    import platformdirs

    return Path(platformdirs.user_cache_dir("broadbench")) / "plugins"


class _Param(ctypes.Structure):
    _fields_ = (
        ("name", ctypes.c_char_p),
        ("default_value", ctypes.c_double),
        ("lower", ctypes.c_double),
        ("upper", ctypes.c_double),
        ("unit", ctypes.c_char_p),
        ("doc", ctypes.c_char_p),
        ("flags", ctypes.c_uint32),
        ("n_grid", ctypes.c_uint32),
        ("grid", ctypes.POINTER(ctypes.c_double)),
    )


class _Info(ctypes.Structure):
    _fields_ = (
        ("abi_version", ctypes.c_uint32),
        ("real_size", ctypes.c_uint32),
        ("dims", ctypes.c_uint32),
        ("n_params", ctypes.c_uint32),
        ("params", ctypes.POINTER(_Param)),
        ("state_size", ctypes.c_size_t),
        ("description", ctypes.c_char_p),
    )


@dataclass(frozen=True)
class CPlugin:
    """A loaded plugin: its library, the descriptor the Rust core takes, and what it declared."""

    name: str
    library: Path
    version: str
    descriptor: tuple[int, int, int, int]  # (init address, step address, sizeof(bb_real), state bytes)
    params: tuple[Param, ...]
    dims: int
    description: str
    handle: ctypes.CDLL

    @property
    def precision(self) -> str:
        return "float32" if self.descriptor[2] == 4 else "float64"


def _compiler_for(path: Path) -> list[str]:
    cxx = path.suffix in CXX_SUFFIXES
    value = os.environ.get("CXX" if cxx else "CC") or ("c++" if cxx else "cc")
    return shlex.split(value)


def _compiler_identity(compiler: list[str]) -> str:
    exe = shutil.which(compiler[0])
    if exe is None:
        raise SelectionError(
            f"C compiler '{compiler[0]}' not found",
            hint="install one (e.g. apt install gcc) or set $CC / $CXX",
        )
    out = subprocess.run([*compiler, "--version"], capture_output=True, text=True, check=False)
    return f"{os.path.realpath(exe)} {' '.join(compiler[1:])} {out.stdout.splitlines()[0] if out.stdout else ''}"


def _first_error(stderr: str) -> str:
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    for line in lines:
        if re.search(r"\berror\b", line):
            return line
    return lines[0] if lines else "no compiler output"


def compile_source(path: Path, flags: str | None = None) -> tuple[Path, str]:
    """Compiles ``path`` into the cache (unless already there); returns (library, cache key)."""
    flags = cflags() if flags is None else flags
    compiler = _compiler_for(path)
    source = path.read_bytes()
    key = hashlib.sha256(
        b"\0".join(
            [
                source,
                header_path().read_bytes(),
                _compiler_identity(compiler).encode(),
                flags.encode(),
                path.suffix.encode(),
            ]
        )
    ).hexdigest()[:16]
    library = cache_dir() / key / f"{path.stem}.so"
    if library.is_file():
        return library, key
    library.parent.mkdir(parents=True, exist_ok=True)
    # Written under a temporary name and renamed, so a concurrent or killed compile never leaves half a library.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".so", dir=library.parent)
    os.close(fd)
    cmd = [
        *compiler,
        *shlex.split(flags),
        "-fPIC",
        "-shared",
        f"-I{header_path().parent}",
        f"-I{path.resolve().parent}",
        "-o",
        tmp,
        str(path),
        "-lm",
    ]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise SelectionError(
                f"compiling with {compiler[0]} failed: {_first_error(done.stderr)}",
                where=str(path),
                hint=f"fix the source (flags: {flags}; --cflags to change them)",
            )
        os.replace(tmp, library)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return library, key


def _text(value: bytes | None) -> str:
    return value.decode("utf-8", "replace") if value else ""


def _read_params(info: _Info, where: str) -> tuple[Param, ...]:
    if info.n_params > MAX_PARAMS:
        raise SelectionError(f"declares {info.n_params} parameters, the ABI allows {MAX_PARAMS}", where=where)
    out = []
    for i in range(info.n_params):
        p = info.params[i]
        name = _text(p.name)
        if not name.isidentifier():
            raise SelectionError(f"parameter {i} has name {name!r}, expected an identifier", where=where)
        grid = tuple(float(p.grid[k]) for k in range(p.n_grid)) if p.n_grid and p.grid else None
        try:
            out.append(
                Param(
                    name,
                    float(p.default_value),
                    _text(p.unit),
                    (float(p.lower), float(p.upper)),
                    "log" if p.flags & BB_PARAM_LOG else "linear",
                    grid,
                    _text(p.doc),
                )
            )
        except SelectionError as e:
            raise SelectionError(e.problem, where=where) from None
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        raise SelectionError(f"declares parameter names twice: {names}", where=where)
    return tuple(out)


def _open(library: Path, name: str, version: str) -> CPlugin:
    where = str(library) if library.suffix in LIBRARY_SUFFIXES else name
    try:
        handle = ctypes.CDLL(str(library.resolve()), mode=os.RTLD_NOW | os.RTLD_LOCAL)
    except OSError as e:
        raise SelectionError(f"cannot load the shared library ({e})", where=where) from None
    symbols = {}
    for symbol in ("broadbench_plugin_info", "broadbench_init", "broadbench_step"):
        try:
            symbols[symbol] = getattr(handle, symbol)
        except AttributeError:
            raise SelectionError(
                f"does not export {symbol}",
                where=where,
                hint='define it as declared in broadbench_plugin.h (C++: keep the header\'s extern "C")',
            ) from None
    get_info = symbols["broadbench_plugin_info"]
    get_info.restype = ctypes.POINTER(_Info)
    get_info.argtypes = ()
    ptr = get_info()
    if not ptr:
        raise SelectionError("broadbench_plugin_info() returned NULL", where=where)
    info = ptr.contents
    if info.abi_version != ABI_VERSION:
        raise SelectionError(
            f"is built for plugin ABI version {info.abi_version}, this broadbench speaks version {ABI_VERSION}",
            where=where,
            hint=f"rebuild it against this broadbench's header ({header_path().name}, see `broadbench_plugin.h`)",
        )
    if info.real_size not in (4, 8):
        raise SelectionError(f"has sizeof(bb_real) = {info.real_size}, expected 4 (float) or 8 (double)", where=where)
    if info.dims not in (6, 9):
        raise SelectionError(f"declares dims = {info.dims}, expected 9 (gyr+acc+mag) or 6 (gyr+acc)", where=where)
    params = _read_params(info, where)

    def addr(symbol: str) -> int:
        # A resolved symbol is never NULL; the binding rejects 0 anyway.
        return ctypes.cast(symbols[symbol], ctypes.c_void_p).value or 0

    descriptor = (addr("broadbench_init"), addr("broadbench_step"), int(info.real_size), int(info.state_size))
    return CPlugin(
        name,
        library,
        version,
        descriptor,
        params,
        int(info.dims),
        _text(info.description) or f"C plugin {name}",
        handle,
    )


def load_plugin(name: str) -> CPlugin:
    """Compiles (if a source) and loads the plugin ``name`` (a path); cached per file state and flags."""
    path = Path(name)
    if not path.is_file():
        raise SelectionError(f"C plugin '{name}' does not exist", hint="give the path of a .c/.cpp file or .so library")
    st = path.stat()
    source = path.suffix not in LIBRARY_SUFFIXES
    flags = cflags() if source else ""
    compiler = " ".join(_compiler_for(path)) if source else ""
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, flags, compiler)
    with _lock:
        if key in _LOADED:
            return _LOADED[key]
        if source:
            library, digest = compile_source(path, flags)
        else:
            library, digest = path, hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        plugin = _open(library, name, f"c{ABI_VERSION}-{digest}")
        _LOADED[key] = plugin
        return plugin


# --- running in a child process ------------------------------------------------------------------


class PluginCrashed(RuntimeError):
    """The child process running a C plugin died (e.g. a segfault in the plugin)."""


def _isolated(name: str, fn, *args):
    """``fn(*args)`` in a forked child: a crash of the plugin's code kills only the child.

    The child inherits the loaded trials and library (no copying), returns its result through a
    pipe and exits without running any of the parent's clean-up."""
    read_fd, write_fd = os.pipe()
    with warnings.catch_warnings():
        # Python ≥ 3.12 warns about fork() in a threaded process: the child only runs the kernel
        # (on a thread pool of its own) and the pipe write, then _exit()s.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        os.close(read_fd)
        # The crash is reported by the parent, in one line: no Python fault dump from the child.
        faulthandler.disable()
        code = 0
        try:
            try:
                payload = pickle.dumps(("ok", fn(*args)))
            except BaseException as e:  # noqa: BLE001 (everything goes back to the parent, which decides)
                payload = pickle.dumps(("error", f"{type(e).__name__}: {e}"))
            with os.fdopen(write_fd, "wb") as out:
                out.write(payload)
        except BaseException:  # noqa: BLE001 (not even a broken pipe may return the child into the parent's code)
            code = 1
        finally:
            os._exit(code)
    os.close(write_fd)
    with os.fdopen(read_fd, "rb") as inp:
        data = inp.read()
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        sig = signal.Signals(os.WTERMSIG(status)).name
        raise PluginCrashed(f"C plugin {name} crashed ({sig})")
    if not data:
        raise PluginCrashed(f"C plugin {name}: its process exited with status {os.waitstatus_to_exitcode(status)}")
    kind, value = pickle.loads(data)
    if kind == "error":
        raise ValueError(value)
    return value


def _threads() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _values(plugin: CPlugin, settings: list[dict]) -> np.ndarray:
    names = [p.name for p in plugin.params]
    return np.ascontiguousarray([[s[n] for n in names] for s in settings], dtype=np.float64).reshape(
        len(settings), len(names)
    )


CRASH_RETRIES = 16
"""Child processes a crashed block of one trial may use to find the settings that crash (by halving);
then the rest of that block fails too."""


def grid(plugin: CPlugin, trials: list, settings: list[dict], isolate: bool = True, threads: int | None = None):
    """(S, T, 3) RMSE in rad of every setting on every trial, and {(s, t): reason} of failed cells.

    With ``isolate`` each kernel call runs in a child process; when the plugin crashes, the block is
    retried trial by trial, and a crashing trial's settings are halved to find the ones that crash."""
    from broadbench.algorithms.complementary import grid_trials

    values = _values(plugin, settings)
    prepared = grid_trials(trials)
    rmse = np.full((len(settings), len(trials), 3), np.nan)
    reasons: dict[tuple[int, int], str] = {}

    def run(rows: list[int], cols: list[int]) -> None:
        args = ([prepared[j] for j in cols], plugin.descriptor, np.ascontiguousarray(values[rows]))
        if isolate:
            # A fresh pool in the child: rayon's global pool belongs to the parent's (not copied) threads.
            r, why = _isolated(plugin.name, _core.plugin_grid, *args, threads or _threads())
        else:
            r, why = _core.plugin_grid(*args, threads)
        rmse[np.ix_(rows, cols)] = r
        for k, text in enumerate(why):
            if text:
                reasons[(rows[k // len(cols)], cols[k % len(cols)])] = text

    def halve(rows: list[int], col: int, budget: list[int], crash: str) -> None:
        if len(rows) == 1 or budget[0] <= 0:
            reasons.update({(i, col): crash for i in rows})
            return
        for part in (rows[: len(rows) // 2], rows[len(rows) // 2 :]):
            budget[0] -= 1
            try:
                run(part, [col])
            except PluginCrashed as e:
                halve(part, col, budget, str(e))

    rows, cols = list(range(len(settings))), list(range(len(trials)))
    try:
        run(rows, cols)
    except PluginCrashed as e:
        for j in cols:
            try:
                run(rows, [j]) if len(cols) > 1 else halve(rows, j, [CRASH_RETRIES], str(e))
            except PluginCrashed as crash:
                halve(rows, j, [CRASH_RETRIES], str(crash))
    return rmse, reasons


def trajectory(plugin: CPlugin, trial, values: dict, isolate: bool = True) -> np.ndarray:
    """The plugin's (N, 4) sensor-to-ENU estimate on one trial."""
    from broadbench.algorithms.complementary import imu_arrays

    args = (*imu_arrays(trial), float(trial.rate), plugin.descriptor, [values[p.name] for p in plugin.params])
    return _isolated(plugin.name, _core.plugin_run, *args) if isolate else _core.plugin_run(*args)


def as_algorithm(plugin: CPlugin) -> Algorithm:
    """The plugin as a registered algorithm with a fused grid kernel."""

    def estimator(trial, variant: str, params: dict) -> np.ndarray:
        return trajectory(plugin, trial, params)

    def grid_kernel(trials, variant: str, settings: list[dict]):
        return grid(plugin, trials, settings)

    return Algorithm(
        plugin.name,
        plugin.description,
        estimator,
        params=plugin.params,
        uses_mag=plugin.dims == 9,
        runs_in="plugin",
        version=plugin.version,
        grid_kernel=grid_kernel,
        dims="9D" if plugin.dims == 9 else "6D",
        source=f"{plugin.name} ({plugin.precision}, {plugin.library.name})",
    )


def canonical(name: str) -> str:
    """The name results are stored under: the path as given, normalised (``./f.c`` is ``f.c``)."""
    return os.path.normpath(name)


def resolve(name: str) -> Algorithm:
    """The algorithm of the C plugin at path ``name`` (compiled and loaded as needed)."""
    return as_algorithm(load_plugin(canonical(name)))
