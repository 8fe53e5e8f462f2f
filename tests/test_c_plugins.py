"""C plugins (``*.c``/``*.cpp``/``*.so`` through broadbench_plugin.h): x-io's filters in C against the
built-in Rust ones bit for bit, and every way loading or running a plugin can fail."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from broadbench import _core
from broadbench.algorithms import cplugin, get
from broadbench.cli.main import run
from broadbench.errors import SelectionError
from broadbench.evaluation import FAILED, OK, evaluate_grid
from broadbench.execution import run_grid
from broadbench.metrics import trial_rmse
from broadbench.store import ResultsStore

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "plugins"
pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler (cc)")

# A float64 plugin whose parameter chooses how it misbehaves: 1 dereferences NULL at the first step
# of trials whose first gyroscope x sample is negative, 2 returns NaN from sample 10, 3 fails init.
MISCHIEF = r"""
#include "broadbench_plugin.h"
#include <math.h>
#include <stddef.h>
typedef struct { double q[4]; double mode; int negative; long k; } st;
static const bb_param params[] = {{"mode", 0.0, 0.0, 3.0, "", "what goes wrong", 0, 0, NULL}};
BROADBENCH_PLUGIN_INFO(params, sizeof(st), 9, "misbehaving test plugin")
int broadbench_init(void *s_, const double *p, double rate, const double q0[4],
                    const double g[3], const double a[3], const double m[3]) {
    st *s = (st *)s_;
    for (int i = 0; i < 4; i++) s->q[i] = q0[i];
    s->mode = p[0];
    s->negative = g[0] < 0;
    return p[0] == 3.0 ? 42 : 0;
}
void broadbench_step(void *s_, const double g[3], const double a[3], const double m[3], double q[4]) {
    st *s = (st *)s_;
    if (s->mode == 1.0 && s->negative) { volatile int *null = NULL; *null = 1; }
    for (int i = 0; i < 4; i++) q[i] = (s->mode == 2.0 && s->k >= 10) ? NAN : s->q[i];
    s->k++;
}
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A cold plugin cache per test."""
    monkeypatch.setenv("BROADBENCH_CACHE", str(tmp_path / "cache"))
    cplugin.set_cflags(None)
    yield tmp_path / "cache" / "plugins"
    cplugin.set_cflags(None)


@pytest.fixture(scope="module")
def all_trials(dataset):
    return dataset.trials()


def write(folder: Path, name: str, text: str) -> str:
    path = folder / name
    path.write_text(text)
    return str(path)


XIO = {
    "madgwick": ("madgwick_xio.c", [{"beta": 0.01}, {"beta": 0.12}, {"beta": 0.3}]),
    "mahony": ("mahony_xio.c", [{"Kp": 0.74, "Ki": 0.0012}, {"Kp": 0.1, "Ki": 0.0}, {"Kp": 2.0, "Ki": 0.004}]),
}


@pytest.mark.parametrize("builtin", sorted(XIO))
def test_xio_in_c_reproduces_the_builtin_bit_for_bit(builtin, all_trials):
    """Identical trajectories, hence identical per-trial RMSE as `eval` scores them (the exact metric), on
    every present trial at three settings. The fused grids score with lane metrics: the plugin's, in
    float64, is within 5e-11 relative of the exact one (its polynomial atan2's bound, which an RMSE
    inherits; 1e-10 asserted); the built-in's float32 lanes agree to 1e-6° (the bound tests/test_filters.py
    states for those lanes)."""
    source, settings = XIO[builtin]
    plugin = get(str(EXAMPLES / source))
    assert plugin.version.startswith(f"c{cplugin.ABI_VERSION}-")
    ours = evaluate_grid(all_trials, plugin.name, settings)
    assert (ours.status == OK).all(), ours.reasons
    lanes = evaluate_grid(all_trials, builtin, settings, variant="xio")
    exact = np.empty_like(ours.rmse_deg)
    for i, s in enumerate(settings):
        for j, trial in enumerate(all_trials):
            q_builtin = get(builtin).estimate(trial, variant="xio", **s)
            q_plugin = plugin.estimate(trial, **s)
            assert np.array_equal(q_plugin, q_builtin), (s, trial.name)
            r = trial_rmse(q_builtin, trial.opt_quat, trial.movement)
            exact[i, j] = [r.total, r.heading, r.inclination]
    np.testing.assert_allclose(ours.rmse_deg, exact, rtol=1e-10, atol=0)
    assert np.abs(ours.rmse_deg - lanes.rmse_deg).max() < 1e-6


def test_declared_parameters_become_params(cache):
    algo = get(str(EXAMPLES / "mahony_xio.c"))
    kp, ki = algo.params
    assert (kp.name, kp.default, kp.unit, kp.bounds) == ("Kp", 0.5, "rad/s", (0.0, 100.0))
    assert (ki.name, ki.unit) == ("Ki", "rad/s²")
    # The paper's grids, as the built-in Mahony declares them.
    mahony = get("mahony")
    assert kp.paper_grid == mahony.param("Kp").paper_grid and ki.paper_grid == mahony.param("Ki").paper_grid
    assert algo.grid_kernel is not None and algo.runs_in == "plugin" and algo.dims == "9D"


def test_compile_error_is_one_line_with_the_first_error(tmp_path, cache):
    path = write(tmp_path, "broken.c", '#include "broadbench_plugin.h"\nint f(void) { return undefined_name; }\n')
    with pytest.raises(SelectionError) as e:
        get(path)
    text = str(e.value)
    assert "\n" not in text and "compiling with cc failed" in text and "undefined_name" in text and "error" in text


def test_missing_symbol_and_wrong_abi_are_named(tmp_path, cache):
    no_step = MISCHIEF[: MISCHIEF.index("void broadbench_step")]
    with pytest.raises(SelectionError, match="does not export broadbench_step"):
        get(write(tmp_path, "no_step.c", no_step))
    future = MISCHIEF.replace(
        '#include "broadbench_plugin.h"',
        '#include "broadbench_plugin.h"\n#undef BROADBENCH_PLUGIN_ABI\n#define BROADBENCH_PLUGIN_ABI 99',
    )
    with pytest.raises(SelectionError, match="built for plugin ABI version 99, this broadbench speaks version 1"):
        get(write(tmp_path, "future.c", future))


def test_cpp_with_extern_c_and_a_prebuilt_library_load(tmp_path, cache, dataset):
    trial = dataset.load("02")
    cpp = write(tmp_path, "mischief.cpp", MISCHIEF.replace("volatile int *null = NULL", "volatile int *null = nullptr"))
    via_cpp = get(cpp).estimate(trial)
    lib = tmp_path / "libmischief.so"
    include = cplugin.header_path().parent
    src = write(tmp_path, "mischief.c", MISCHIEF)
    subprocess.run(["cc", "-O2", "-fPIC", "-shared", f"-I{include}", "-o", str(lib), src, "-lm"], check=True)
    prebuilt = get(str(lib))
    assert np.array_equal(prebuilt.estimate(trial), via_cpp)
    # Mode 0 holds the published initial orientation on every sample.
    q0 = _core.initial_orientation(trial.acc[0].tolist(), trial.mag[0].tolist())
    assert np.array_equal(via_cpp, np.tile(q0, (trial.n_samples, 1)))


def test_a_crash_or_nan_fails_its_cells_and_the_run_goes_on(tmp_path, cache, dataset):
    trials = dataset.trials("1,2,6,24")
    negative = [t.gyr[0, 0] < 0 for t in trials]
    assert any(negative) and not all(negative)  # the crash hits some trials only
    name = write(tmp_path, "mischief.c", MISCHIEF)
    grid = evaluate_grid(trials, name, [{"mode": 0.0}, {"mode": 1.0}, {"mode": 2.0}, {"mode": 3.0}])
    assert (grid.status[0] == OK).all()
    for j, neg in enumerate(negative):
        assert grid.status[1, j] == (FAILED if neg else OK)
        if neg:
            assert "crashed (SIGSEGV)" in grid.reasons[(1, j)]
    assert (grid.status[2] == FAILED).all() and "NaN/Inf quaternion at sample 10" in grid.reasons[(2, 0)]
    assert (grid.status[3] == FAILED).all() and "broadbench_init returned 42" in grid.reasons[(3, 0)]
    with pytest.raises(cplugin.PluginCrashed, match="crashed"):
        get(name).estimate(trials[negative.index(True)], mode=1.0)


def test_resume_from_the_store_and_editing_the_source_recomputes(tmp_path, cache, dataset):
    trials = dataset.trials("2,24")
    src = tmp_path / "mahony.c"
    src.write_text((EXAMPLES / "mahony_xio.c").read_text())
    store = ResultsStore(tmp_path / "r.sqlite")
    grid = {"Kp": [0.5, 1.0], "Ki": [0.0]}
    first = run_grid(trials, str(src), grid, store=store)
    again = run_grid(trials, str(src), grid, store=store)
    assert (first.computed, again.computed, again.reused) == (4, 0, 4)
    assert np.array_equal(first.grid.rmse_deg, again.grid.rmse_deg)
    version = get(str(src)).version
    src.write_text(src.read_text().replace("x-io MahonyAHRS in C", "x-io MahonyAHRS in C, edited"))
    assert get(str(src)).version != version
    assert run_grid(trials, str(src), grid, store=store).computed == 4
    cplugin.set_cflags("-O1 -ffp-contract=off")
    assert run_grid(trials, str(src), grid, store=store).computed == 4


def test_names_from_a_store_never_load_code(tmp_path, cache):
    path = write(tmp_path, "never.c", MISCHIEF)
    with pytest.raises(SelectionError, match="not loaded"):
        get(path, load=False)
    assert not cache.exists()  # nothing was compiled


def test_cli_eval_search_and_flags(tmp_path, cache, capsys, data_dir):
    src = str(EXAMPLES / "madgwick_xio.c")
    common = ["--data", str(data_dir), "--trials", "2,24", "--json"]
    assert run(["eval", src, "--param", "beta=0.12", *common]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_trials"] == 2
    db = str(tmp_path / "s.sqlite")
    assert (
        run(["search", src, "--grid", "beta=0.05,0.1", "--store", db, "--cflags", "-O3 -ffp-contract=off", *common])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["search"]["computed"] == 4 and out["algorithm"] == src
    bad = write(tmp_path, "bad.c", "int x = ;\n")
    assert run(["eval", bad, *common]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.c" in err and "error" in err


def test_readme_c_tier_runs_as_written(tmp_path, cache, monkeypatch, capsys, data_dir, dataset):
    """The cf.c of docs/own-filter.md is examples/cf.c, gives the class's RMSE (the same float64 filter, rounding
    only), and the C tier's commands run from the folder holding it."""
    import re

    from docs_support import DOCS, markdown_section

    section = markdown_section(DOCS / "own-filter.md", "Your own filter, fast")
    source = re.search(r"```c\n// cf\.c\n(.*?)```", section, re.S).group(1)
    assert source == (EXAMPLES.parent / "cf.c").read_text(encoding="utf-8")
    (tmp_path / "cf.c").write_text(source)
    trial = dataset.trials("24")[0]
    scores = []
    for algo in (get(str(tmp_path / "cf.c")), get(f"{EXAMPLES.parent / 'cf_class.py'}:Complementary")):
        r = trial_rmse(algo.estimate(trial, gain=1.0), trial.opt_quat, trial.movement)
        scores.append([r.total, r.heading, r.inclination])
    np.testing.assert_allclose(scores[0], scores[1], rtol=0, atol=1e-9)
    stated = float(re.search(r"`cf\.c` gives the same ([0-9.]+)° on trial 24", section).group(1))
    assert scores[0][0] == pytest.approx(stated, abs=5e-5)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("BROADBENCH_DATA", str(data_dir))
    c_part = section[section.index("**C plugins.**") :]
    for line in re.search(r"```sh\n(.*?)```", c_part, re.S).group(1).strip().splitlines():
        argv = line.split()[1:]
        if "--trials" not in argv:
            argv += ["--trials", "02"]  # the search, on one trial to keep the test short
        assert run([*argv, "--json"]) == 0, argv
        capsys.readouterr()
