"""``make bench``: speed of the Madgwick/Mahony kernels, the paper's grids and peers, in one table.

Every ratio in the table is between numbers measured in this run. Per-core rates divide the steps by
the process CPU time of a one-thread run (robust to other load on a shared machine); "all cores"
rates and grid wall times are wall clock. A filter step is one sample of one setting, the fused RMSE
metric included.

    python benchmarks/run.py [--json out.json] [--quick]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from broadbench import _core, trials_note
from broadbench.algorithms import get
from broadbench.algorithms.complementary import BETA_GRID, KI_GRID, KP_GRID, grid_trials, madgwick_grid, mahony_grid
from broadbench.algorithms.fusion import fusion_grid
from broadbench.algorithms.kalman import guo_grid, lig_grid
from broadbench.algorithms.numba_plugin import SETTINGS_PER_BLOCK
from broadbench.cli.output import print_table, set_wide
from broadbench.data import Dataset
from broadbench.evaluation import evaluate_grid, expand_grid
from broadbench.metrics import trial_rmse

KERNELS = [("madgwick", v) for v in ("xio", "fixed", "fixed64")] + [("mahony", v) for v in ("xio", "f64")]
GRIDS = {"madgwick": {"beta": list(BETA_GRID)}, "mahony": {"Kp": list(KP_GRID), "Ki": list(KI_GRID)}}
STEP_TRIAL = "02_undisturbed_slow_rotation_B"


def settings_for(name: str, n: int) -> list[dict]:
    if name == "madgwick":
        return [{"beta": b} for b in np.linspace(0.01, 0.3, n)]
    return [{"Kp": kp, "Ki": ki} for kp, ki in zip(np.linspace(0.02, 2.0, n), np.linspace(0.0, 0.004, n), strict=True)]


SECTION_B_PAIRS = 5
"""Kernel-alone and end-to-end runs of section (b), taken in turn."""


def timed(fn) -> tuple[float, float]:
    """(wall s, process CPU s) of one call."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def kernel_rates(trials, quick: bool) -> list[dict]:
    """(a) steps/s: scalar kernel and lane kernel on one core, lane kernel on all cores.

    Each rate is the difference of two grid sizes; the trial preparation (cast, normalise, reference
    into the filter frame) is done once and reused by every later grid, so it is timed on its own
    (its row) and the one-setting rate is one setting's grid on prepared trials.
    """
    n_samples = sum(t.n_samples for t in trials)
    rows = []
    for name, variant in KERNELS:
        kernel = madgwick_grid if name == "madgwick" else mahony_grid

        def run(isa, threads, n, repeat=1, kernel=kernel, variant=variant, name=name):
            """Best of `repeat` (time, CPUs busy): a difference of two times amplifies their noise."""
            runs = [
                timed(lambda: kernel(trials, variant, settings_for(name, n), isa=isa, threads=threads))
                for _ in range(repeat)
            ]
            return min((cpu if threads == 1 else wall, cpu / wall) for wall, cpu in runs)

        precision = _core.grid_precision(name, variant)
        prep = min(
            timed(lambda: _core.PreparedTrials(grid_trials(trials), precision))[1]  # noqa: B023
            for _ in range(3)
        )
        res, busy = {}, 1.0
        for mode, isa, threads, (lo, hi) in (
            ("scalar, 1 core", "scalar", 1, (4, 12 if quick else 32)),
            ("lanes, 1 core", "auto", 1, (64, 256)),
            ("lanes, all cores", "auto", None, (128, 512)),
        ):
            (t_lo, _), (t_hi, busy) = run(isa, threads, lo, repeat=3), run(isa, threads, hi, repeat=3)
            per_setting = (t_hi - t_lo) / (hi - lo)
            res[mode] = n_samples / per_setting
            if isa == "scalar":
                one = n_samples / run(isa, 1, 1, repeat=3)[0]
        for mode, rate in res.items():
            ratio = ""
            if mode == "scalar, 1 core":
                ratio = f"4 settings interleaved; one setting alone {one / 1e6:.1f} (serial latency)"
            elif mode == "lanes, 1 core":
                ratio = f"{rate / res['scalar, 1 core']:.1f}× scalar"
            elif mode == "lanes, all cores":
                ratio = f"{rate / res['lanes, 1 core']:.2f}× one core, {busy:.1f} CPUs busy"
            rows.append(
                {
                    "item": "(a) filter steps/s",
                    "what": f"{name} {variant}",
                    "mode": mode,
                    "value": rate / 1e6,
                    "unit": "M steps/s",
                    "ratio": ratio,
                }
            )
        rows.append(
            {
                "item": "(a) trial preparation",
                "what": f"{name} {variant}",
                "mode": "scalar, 1 core, once per grid",
                "value": prep / n_samples * 1e9,
                "unit": "ns/sample",
                "ratio": "",
            }
        )
    return rows


def scalar_kernel_rates(trials) -> list[dict]:
    """(a) the fused grids of the filters without lane kernels (LIG, GUO, Fusion): one setting per task
    on every core, the error metric included; CPU time per filter step, best of three."""
    n_samples = sum(t.n_samples for t in trials)
    rows = []
    for name, kernel in (("lig", lig_grid), ("guo", guo_grid), ("fusion", fusion_grid)):
        settings = [{p.name: p.default for p in get(name).params}] * 8
        wall, cpu = min(timed(functools.partial(kernel, trials, "9D", settings)) for _ in range(3))
        rows.append(
            {
                "item": "(a) filter step, no lanes",
                "what": f"{name} 9D",
                "mode": "fused grid, 8 settings, all cores",
                "value": cpu / (len(settings) * n_samples) * 1e9,
                "unit": "ns CPU/step",
                "ratio": f"{len(settings) * n_samples / wall / 1e6:.1f} M steps/s wall",
            }
        )
    return rows


def grid_walls(data_dir: str, quick: bool) -> tuple[list[dict], dict]:
    """(b) the paper's full grids on all present trials, data loading included."""
    rows, walls = [], {}
    for name in ("madgwick", "mahony"):
        start = time.perf_counter()
        trials = Dataset.open(data_dir).trials()
        grid = evaluate_grid(trials, name, GRIDS[name], variant="xio")
        wall = time.perf_counter() - start
        walls[name] = wall
        steps = len(grid.settings) * sum(t.n_samples for t in trials)
        rows.append(
            {
                "item": "(b) paper grid, evaluate_grid",
                "what": f"{name} xio, {len(grid.settings)} settings",
                "mode": f"{trials_note(len(trials))}",
                "value": wall,
                "unit": "s wall",
                "ratio": f"{steps / wall / 1e6:.0f} M steps/s",
            }
        )
    return rows, walls


CLI_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
"""The environment the CLI rows run in: Python's default bytecode cache on, as on a user's machine (a
sandbox or CI that sets PYTHONDONTWRITEBYTECODE compiles every changed module on every start)."""


def _search_cli(exe: str, name: str, data_dir: str, store: Path | None = None) -> tuple[bool, float, float, str]:
    """One ``broadbench search NAME --variant xio`` on ``store`` (default: a fresh one): (ok, wall s, CPU s
    of the process and its threads, stderr tail)."""
    return _run_search([exe, "search", name, "--variant", "xio", "--data", data_dir], store)


def _run_search(cmd: list[str], store: Path | None = None) -> tuple[bool, float, float, str]:
    """``cmd --store STORE --json`` (default: a fresh store): (ok, wall s, CPU s of the process and its
    threads, stderr tail)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = store or Path(tmp) / "s.sqlite"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run(
            [*cmd, "--store", str(path), "--json"], check=False, capture_output=True, text=True, env=CLI_ENV
        )
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return proc.returncode == 0, wall, cpu, proc.stderr.strip()[-80:]


def _median_range(ratios: list[float]) -> str:
    """``+12% (+9%…+15%)``: the median of ``ratios`` (sorted, each a ratio minus 1) and their range."""
    median = statistics.median(ratios)
    return f"{median:+.0%} ({ratios[0]:+.0%}…{ratios[-1]:+.0%})"


def search_overhead(data_dir: str, quick: bool) -> list[dict]:
    """(b) the paper's grids end to end through ``broadbench search`` (CLI start-up, trial loading,
    store writes, summary) against the fused kernel alone on the same trials, both in this run, taken in
    turn :data:`SECTION_B_PAIRS` times. The value is the best end-to-end run; the overhead column is end
    to end over kernel-only, in wall time and in process CPU time, the median over the pairs of each
    pair's ratio with its range: the host's speed drifts by tens of percent within a minute, and a
    kernel run and the search run right after it see the same phase, where the best of each side may
    come from different phases. The warm row runs the search again on a store that holds every cell:
    start-up, trial loading, lookup and summary only."""
    exe = shutil.which("broadbench") or str(Path(sys.executable).parent / "broadbench")
    if not Path(exe).exists():
        return []
    trials = Dataset.open(data_dir).trials()
    rows = []
    for name in ("madgwick",) if quick else ("madgwick", "mahony"):
        kernel = madgwick_grid if name == "madgwick" else mahony_grid
        settings = expand_grid(GRIDS[name])
        kernel(trials, "xio", settings[:64])  # trials prepared once, as the search's chunks reuse them
        # Kernel and search in turn: a host whose speed drifts during the section slows both sides
        # alike instead of whichever ran last.
        kernels, runs = [], []
        for _ in range(SECTION_B_PAIRS):
            kernels.append(timed(functools.partial(kernel, trials, "xio", settings)))
            runs.append(_search_cli(exe, name, data_dir))
        wall_k, cpu_k = min(k[0] for k in kernels), min(k[1] for k in kernels)
        ok = all(r[0] for r in runs)
        wall_e, cpu_e = min(r[1] for r in runs), min(r[2] for r in runs)
        walls = sorted(r[1] / k[0] - 1 for k, r in zip(kernels, runs, strict=True))
        cpus = sorted(r[2] / k[1] - 1 for k, r in zip(kernels, runs, strict=True))
        rows.append(
            {
                "item": "(b) paper grid, end to end",
                "what": f"broadbench search {name} --variant xio",
                "mode": "fresh store, CLI start-up (bytecode cached), trial loading, store writes, summary; "
                f"best of {SECTION_B_PAIRS}, each right after a kernel-alone run; overhead: median (range) of "
                "the pairs' ratios",
                "value": wall_e if ok else float("nan"),
                "unit": "s wall",
                "ratio": f"kernel alone {wall_k:.2f} s wall, {cpu_k:.2f} s CPU; end to end {cpu_e:.2f} s CPU"
                if ok
                else f"failed: {runs[-1][3]}",
                "overhead": f"{_median_range(walls)} wall, {_median_range(cpus)} CPU" if ok else "",
            }
        )
        if name != "madgwick":
            continue
        with tempfile.TemporaryDirectory() as tmp:
            store = Path(tmp) / "s.sqlite"
            runs = [_search_cli(exe, name, data_dir, store) for _ in range(4)][1:]  # the first fills the store
        ok = all(r[0] for r in runs)
        wall_w, cpu_w = min(r[1] for r in runs), min(r[2] for r in runs)
        rows.append(
            {
                "item": "(b) paper grid, warm",
                "what": f"broadbench search {name} --variant xio",
                "mode": "every cell in the store: CLI start-up (bytecode cached), trial loading, lookup, summary; "
                "best of 3",
                "value": wall_w if ok else float("nan"),
                "unit": "s wall",
                "ratio": f"{cpu_w:.2f} s CPU; fresh end to end {wall_e:.2f} s wall" if ok else f"failed: {runs[-1][3]}",
            }
        )
    return rows


def baseline(data_dir: str, walls: dict, quick: bool) -> list[dict]:
    """(c) one scalar run per setting and trial into an (N, 4) array, then the NumPy metric."""
    trials = Dataset.open(data_dir).trials()
    rows = []
    for name in ("madgwick", "mahony"):
        algo = get(name)
        settings = expand_grid(GRIDS[name])
        sample = settings[:: max(1, len(settings) // (3 if quick else 12))]
        start = time.perf_counter()
        for s in sample:
            for t in trials:
                trial_rmse(algo.estimate(t, "xio", **s), t.opt_quat, t.movement, impl="numpy")
        per_setting = (time.perf_counter() - start) / len(sample)
        full = per_setting * len(settings)
        rows.append(
            {
                "item": "(c) straightforward baseline",
                "what": f"{name} xio, {len(settings)} settings",
                "mode": f"measured on {len(sample)} settings, scaled",
                "value": full,
                "unit": "s wall",
                "ratio": f"fused grid {full / walls[name]:.0f}× faster",
            }
        )
    return rows


def peers(data_dir: str) -> list[dict]:
    """(d) samples/s of one run over one trial."""
    t = Dataset.open(data_dir).trials(STEP_TRIAL)[0]
    n = t.n_samples
    runs = {
        "broadbench madgwick xio (Rust, one run → (N,4))": lambda: get("madgwick").estimate(t, "xio", beta=0.1),
        "broadbench mahony xio (Rust, one run → (N,4))": lambda: get("mahony").estimate(t, "xio"),
        "broadbench fusion 9D (Rust, one run → (N,4))": lambda: get("fusion").estimate(t, "9D"),
    }
    try:
        import vqf

        runs["vqf VQF.updateBatch (C++)"] = lambda: vqf.VQF(1.0 / t.rate).updateBatch(t.gyr, t.acc, t.mag)
    except ImportError:
        pass
    try:
        import imufusion

        def fusion():
            ahrs = imufusion.Ahrs()
            gyr, acc = np.rad2deg(t.gyr), t.acc / 9.80665
            for k in range(n):
                ahrs.update(gyr[k], acc[k], t.mag[k])

        runs["imufusion Ahrs.update (C, Python loop)"] = fusion
    except ImportError:
        pass
    try:
        import ahrs

        runs["ahrs Madgwick (NumPy)"] = lambda: ahrs.filters.Madgwick(gyr=t.gyr, acc=t.acc, mag=t.mag, frequency=t.rate)
    except ImportError:
        pass

    def best(fn) -> float:
        """Best of three wall times (the first call also pays page faults), one for a run over 1 s."""
        first = timed(fn)[0]
        return first if first > 1.0 else min(first, *(timed(fn)[0] for _ in range(2)))

    rates = {label: n / best(fn) for label, fn in runs.items()}
    ours = rates["broadbench madgwick xio (Rust, one run → (N,4))"]
    return [
        {
            "item": "(d) peers, one trial",
            "what": label,
            "mode": f"{t.name}, {n} samples",
            "value": r / 1e6,
            "unit": "M samples/s",
            "ratio": "" if label.startswith("broadbench") else f"madgwick {ours / r:.1f}× faster",
        }
        for label, r in rates.items()
    ]


ROOT = Path(__file__).resolve().parents[1]
NUMBA_PORTS = {  # x-io ports written as numba plugins (float64), and the built-in they reproduce
    "madgwick": (f"{ROOT / 'tests' / 'numba_filters.py'}:Madgwick", "fixed64"),
    "mahony": (f"{ROOT / 'tests' / 'numba_filters.py'}:Mahony", "f64"),
}


def numba_plugin_rows(data_dir: str, quick: bool) -> list[dict]:
    """(e) numba plugins against the built-in kernels, same run: per-core rates, the paper's grids,
    the end-to-end search on a cold and a warm compile cache, threads against processes, and the
    docs' complementary filter (examples/cf_*.py) as a pure-Python class against the same filter in numba."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return [
            {
                "item": "(e) numba plugins",
                "what": "skipped",
                "mode": "",
                "value": float("nan"),
                "unit": "",
                "ratio": "numba is not installed (pip install 'broadbench[numba]')",
            }
        ]
    trials = Dataset.open(data_dir).trials()
    n_samples = sum(t.n_samples for t in trials)
    rows = []

    def row(what, mode, value, unit, ratio=""):
        rows.append(
            {"item": "(e) numba plugins", "what": what, "mode": mode, "value": value, "unit": unit, "ratio": ratio}
        )

    for name, (ref, variant) in NUMBA_PORTS.items():
        plugin = get(ref).grid_kernel.plugin
        plugin.driver()  # compiled (or loaded from the cache) outside the timings
        builtin = madgwick_grid if name == "madgwick" else mahony_grid

        def cpu(fn, n, repeat=3, name=name):
            return min(timed(lambda: fn(settings_for(name, n)))[1] for _ in range(repeat))

        def ours(st, plugin=plugin):
            return plugin.grid(trials, st, threads=1)

        def scalar(st, builtin=builtin, variant=variant):
            return builtin(trials, variant, st, isa="scalar", threads=1)

        lo, hi = 4, 12 if quick else 32
        per = {k: (cpu(f, hi) - cpu(f, lo)) / (hi - lo) for k, f in (("numba", ours), ("scalar", scalar))}
        one = n_samples / cpu(scalar, 1)  # prepared trials are reused: a grid of one setting is its steps
        rate = n_samples / per["numba"]
        row(
            f"{name} as a numba plugin ({variant} port)",
            f"1 core, blocks of {SETTINGS_PER_BLOCK} settings",
            rate / 1e6,
            "M steps/s",
            f"{rate / one:.0%} of the built-in scalar kernel's one-setting rate ({one / 1e6:.1f} M); "
            f"scalar kernel, 4 interleaved: {n_samples / per['scalar'] / 1e6:.1f} M",
        )
        grid = GRIDS[name]
        settings = expand_grid(grid)
        if quick and name == "mahony":
            settings = settings[:: len(settings) // 164]
        for label, algo, var in (("built-in", name, variant), ("numba plugin", ref, None)):
            wall, _ = timed(lambda: evaluate_grid(trials, algo, settings, variant=var))  # noqa: B023
            full = wall * len(expand_grid(grid)) / len(settings)
            row(
                f"{name} paper grid, {label}",
                f"{len(expand_grid(grid))} settings, all cores, evaluate_grid"
                + ("" if len(settings) == len(expand_grid(grid)) else f" (measured on {len(settings)}, scaled)"),
                full,
                "s wall",
                f"{len(expand_grid(grid)) * n_samples / full / 1e6:.0f} M steps/s",
            )
    exe = shutil.which("broadbench") or str(Path(sys.executable).parent / "broadbench")
    ref = NUMBA_PORTS["madgwick"][0]
    key = get(ref).grid_kernel.plugin.key
    from broadbench.algorithms.numba_plugin import cache_root

    cpu: dict[str, float] = {}
    for cache in ("cold", "warm"):
        if cache == "cold":  # this plugin's driver and machine code removed: compiled in the run
            for f in [*cache_root().glob(f"bb_numba_{key}*"), *cache_root().glob(f"__pycache__/bb_numba_{key}*")]:
                f.unlink()
        cmd = [exe, "search", ref, "--grid", "beta=0.01:0.30:0.01", "--data", data_dir]
        ok, wall, cpu[cache], err = _run_search(cmd)
        # CPU time holds on a loaded machine; cold minus warm is what the compile costs.
        compile_cpu = f"; compile {cpu['cold'] - cpu['warm']:.2f} s CPU" if cache == "warm" else ""
        row(
            "broadbench search <numba Madgwick> 30 β",
            f"end to end, fresh store, {cache} compile cache",
            wall if ok else float("nan"),
            "s wall",
            f"{cpu[cache]:.2f} s CPU{compile_cpu}" if ok else f"failed: {err}",
        )
    rows += _threads_vs_processes(trials)
    rows += _complementary_tiers(trials)
    return rows


def _threads_vs_processes(trials) -> list[dict]:
    """Per-cell execution (no fused kernel) of a GIL-free numba plugin and of vqf, on a pool of
    2 threads against 2 processes."""
    from dataclasses import replace

    from broadbench.algorithms import register
    from broadbench.execution import run_grid

    cases = [
        (
            "numba Madgwick, estimator only",
            replace(get(NUMBA_PORTS["madgwick"][0]), grid_kernel=None),
            {"beta": [0.05, 0.1, 0.15, 0.2]},
        )
    ]
    try:
        import vqf  # noqa: F401

        cases.append(("vqf 9D", get("vqf"), {"tauAcc": [1.0, 3.0], "tauMag": [3.0, 9.0]}))
    except ImportError:
        pass
    rows = []
    for label, algo, grid in cases:
        algo.estimate(trials[0])  # compiled or loaded before the pools start (forked workers inherit it)
        walls = {}
        for pool in ("threads", "processes"):
            name = f"bench-{pool}-{algo.name}"
            register(replace(algo, name=name, releases_gil=pool == "threads", runs_in="python"))
            walls[pool], _ = timed(lambda: run_grid(trials, name, grid, jobs=2))  # noqa: B023
        for pool, wall in walls.items():
            rows.append(
                {
                    "item": "(e) threads or processes",
                    "what": label,
                    "mode": f"2 {pool}, {len(expand_grid(grid)) * len(trials)} cells",
                    "value": wall,
                    "unit": "s wall",
                    "ratio": "" if pool == "processes" else f"{walls['processes'] / wall:.2f}× processes",
                }
            )
    return rows


def _complementary_tiers(trials) -> list[dict]:
    """The docs' complementary filter: the pure-Python class against the numba plugin, per sample."""
    t = next(t for t in trials if t.name.startswith("24"))
    tiers = {
        "pure-Python class": f"{ROOT / 'examples' / 'cf_class.py'}:Complementary",
        "numba plugin": f"{ROOT / 'examples' / 'cf_numba.py'}:Complementary",
    }
    per_sample = {}
    for label, ref in tiers.items():
        algo = get(ref)
        if algo.grid_kernel is not None:
            algo.grid_kernel.plugin.driver()
            cpu = min(
                timed(lambda: algo.grid_kernel([t], "default", [{"gain": 1.0}], threads=1))[1]  # noqa: B023
                for _ in range(3)
            )
        else:
            cpu = timed(lambda: algo.estimate(t, gain=1.0))[1]  # noqa: B023
        per_sample[label] = cpu / t.n_samples
    return [
        {
            "item": "(e) your own filter, fast",
            "what": f"docs complementary filter, {label}",
            "mode": f"{t.name}, {t.n_samples} samples, 1 core",
            "value": v * 1e9,
            "unit": "ns/sample",
            "ratio": "" if label.startswith("pure") else f"{per_sample['pure-Python class'] / v:.0f}× the class",
        }
        for label, v in per_sample.items()
    ]


EXAMPLES = ROOT / "examples"
C_PORTS = {"madgwick": EXAMPLES / "plugins" / "madgwick_xio.c", "mahony": EXAMPLES / "plugins" / "mahony_xio.c"}


def c_plugin_rows(data_dir: str, quick: bool) -> list[dict]:
    """(e) C plugins (x-io's filters in C, float32) against the built-in kernels, same run: per-core
    rates, the paper's grids through evaluate_grid, the end-to-end 30-β search on a cold compile
    cache, and the docs' complementary filter in C against the pure-Python class."""
    from broadbench.algorithms import cplugin

    if shutil.which("cc") is None:
        return [_c_row("skipped", "", float("nan"), "", "no C compiler (cc) on this machine")]
    trials = Dataset.open(data_dir).trials()
    n_samples = sum(t.n_samples for t in trials)
    rows = []
    for name, source in C_PORTS.items():
        plugin = cplugin.load_plugin(str(source))  # compiled outside the timings
        builtin = madgwick_grid if name == "madgwick" else mahony_grid

        def cpu(fn, n, repeat=3, name=name):
            return min(timed(lambda: fn(settings_for(name, n)))[1] for _ in range(repeat))

        def ours(st, plugin=plugin):
            # In this process (not the crash-isolating child) so that its CPU time is counted.
            return cplugin.grid(plugin, trials, st, isolate=False, threads=1)

        def scalar(st, builtin=builtin):
            return builtin(trials, "xio", st, isa="scalar", threads=1)

        lo, hi = 4, 12 if quick else 32
        per = {k: (cpu(f, hi) - cpu(f, lo)) / (hi - lo) for k, f in (("c", ours), ("scalar", scalar))}
        one = n_samples / cpu(scalar, 1)
        rate = n_samples / per["c"]
        rows.append(
            _c_row(
                f"{name} as a C plugin ({source.name}, float32)",
                "1 core, blocks of 8 settings, lane metric",
                rate / 1e6,
                "M steps/s",
                f"{rate / one:.0%} of the built-in scalar kernel's one-setting rate ({one / 1e6:.1f} M); "
                f"scalar kernel, 4 interleaved: {n_samples / per['scalar'] / 1e6:.1f} M",
            )
        )
        settings = expand_grid(GRIDS[name])
        full = len(settings)
        if quick and name == "mahony":
            settings = settings[:: full // 164]
        for label, algo, variant in (("built-in", name, "xio"), ("C plugin", plugin.name, None)):
            wall, _ = timed(lambda: evaluate_grid(trials, algo, settings, variant=variant))  # noqa: B023
            scaled = wall * full / len(settings)
            rows.append(
                _c_row(
                    f"{name} paper grid, {label}",
                    f"{full} settings, all cores, evaluate_grid"
                    + ("" if len(settings) == full else f" (measured on {len(settings)}, scaled)"),
                    scaled,
                    "s wall",
                    f"{full * n_samples / scaled / 1e6:.0f} M steps/s",
                )
            )
    rows += _c_search_cold(data_dir)
    rows += _c_complementary(trials)
    return rows


def _c_row(what, mode, value, unit, ratio="") -> dict:
    return {"item": "(e) C plugins", "what": what, "mode": mode, "value": value, "unit": unit, "ratio": ratio}


def _c_search_cold(data_dir: str) -> list[dict]:
    """``broadbench search madgwick_xio.c`` (its declared 30-β grid) end to end with a fresh store, the
    plugin's compiled library removed from the cache first (the trial cache stays warm)."""
    from broadbench.algorithms import cplugin

    source = C_PORTS["madgwick"]
    library, _ = cplugin.compile_source(source)
    shutil.rmtree(library.parent)
    compile_s, _ = timed(lambda: cplugin.compile_source(source))
    shutil.rmtree(library.parent)
    exe = shutil.which("broadbench") or str(Path(sys.executable).parent / "broadbench")
    rows = []
    for cache in ("cold", "warm"):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [exe, "search", str(source), "--data", data_dir, "--store", str(Path(tmp) / "s.sqlite"), "--json"]
            start = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=CLI_ENV)
            wall = time.perf_counter() - start
        rows.append(
            _c_row(
                "broadbench search <C Madgwick> 30 β",
                f"end to end, fresh store, {cache} compile cache",
                wall if proc.returncode == 0 else float("nan"),
                "s wall",
                (f"compile alone {compile_s:.2f} s" if cache == "cold" else "")
                if proc.returncode == 0
                else f"failed: {proc.stderr.strip()[-80:]}",
            )
        )
    return rows


def _c_complementary(trials) -> list[dict]:
    """The docs' complementary filter in C (examples/cf.c) against the pure-Python class, per sample."""
    from broadbench.algorithms import cplugin

    t = next(t for t in trials if t.name.startswith("24"))
    plugin = cplugin.load_plugin(str(EXAMPLES / "cf.c"))
    c = min(timed(lambda: cplugin.grid(plugin, [t], [{"gain": 1.0}], isolate=False, threads=1))[1] for _ in range(3))
    rows = [
        _c_row(
            "docs complementary filter, C plugin",
            f"{t.name}, {t.n_samples} samples, 1 core",
            c / t.n_samples * 1e9,
            "ns/sample",
        )
    ]
    cls = EXAMPLES / "cf_class.py"
    if cls.is_file():
        py = timed(lambda: get(f"{cls}:Complementary").estimate(t, gain=1.0))[1] / t.n_samples
        rows[0]["ratio"] = f"{py / (c / t.n_samples):.0f}× the pure-Python class ({py * 1e9:.0f} ns/sample)"
    return rows


def section(label: str, fn, *args):
    """Runs one part of the benchmark, saying on stderr when it starts and how long it took (the whole run
    takes many minutes)."""
    print(f"bench: {label} ...", file=sys.stderr, flush=True)
    start = time.perf_counter()
    out = fn(*args)
    print(f"bench: {label} done in {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    parser.add_argument("--quick", action="store_true", help="fewer baseline settings, no end-to-end Mahony search")
    parser.add_argument("--data", default=os.environ.get("BROADBENCH_DATA"), help="BROAD folder")
    args = parser.parse_args()
    ds = Dataset.open(args.data)
    trials = ds.trials()
    root = str(ds.root)
    rows = section("(a) kernel rates", kernel_rates, trials, args.quick)
    rows += section("(a) kernels without lanes", scalar_kernel_rates, trials)
    grid_rows, walls = section("(b) paper grids", grid_walls, root, args.quick)
    rows += grid_rows + section("(b) end-to-end searches", search_overhead, root, args.quick)
    rows += section("(c) baseline", baseline, root, walls, args.quick) + section("(d) peers", peers, root)
    rows += section("(e) numba plugins", numba_plugin_rows, root, args.quick)
    rows += section("(e) C plugins", c_plugin_rows, root, args.quick)
    load = os.getloadavg()
    machine = (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, lane ISA {_core.cpu_isa()}; "
        f"load average {load[0]:.1f} at the start of the run — a shared machine, so wall-clock numbers vary"
    )
    set_wide(True)  # a benchmark report is read whole: notes and overheads unabbreviated, piped or not
    print_table(
        "broadbench benchmark (make bench)",
        ["item", "what", "mode", "value", "unit", "ratio / note", "overhead"],
        [[r["item"], r["what"], r["mode"], r["value"], r["unit"], r["ratio"], r.get("overhead", "")] for r in rows],
        caption=f"{machine}; grids on {trials_note(len(trials), ds.n_total)}",
    )
    if args.json:
        args.json.write_text(json.dumps({"machine": machine, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
