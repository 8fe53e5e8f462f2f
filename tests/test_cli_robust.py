"""The command line under bad input: no traceback without --debug, one line and exit 2 for bad usage or data,
and every verb's --help. A property test feeds random and mutated argument lists to every verb.

The verbs run in-process (``broadbench.cli.main.run``) on a two-trial dataset cropped from real BROAD trials,
with the network pointed at a closed local port, so a random command line that happens to be valid finishes
in seconds and never downloads anything.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import typer.main
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from broadbench.cli.main import app, run
from broadbench.data import Dataset
from broadbench.prep.write import TrialRecord, write_dataset

EXIT_CODES = {0, 1, 2, 130}
N_CROP = 600  # samples per cropped trial: a whole leaderboard on two of them takes seconds


def _commands(cmd=None, path=()):
    cmd = cmd or typer.main.get_command(app)
    yield path, cmd
    # Through get_command: the root knows its verbs by name and builds each on first use.
    for name in cmd.list_commands(None) if hasattr(cmd, "list_commands") else ():
        yield from _commands(cmd.get_command(None, name), (*path, name))


COMMANDS = dict(_commands())
VERBS = [p for p, c in COMMANDS.items() if p and not getattr(c, "commands", None)]


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory, dataset) -> Path:
    """Two real trials cut to their first N_CROP samples, in BROAD's layout (motion kept where labelled)."""
    root = tmp_path_factory.mktemp("tiny-broad")
    records = []
    for name in ("02_undisturbed_slow_rotation_B", "28_disturbed_stationary_magnet_A"):
        t = dataset.load(name)
        k = slice(2000, 2000 + N_CROP)  # past the initial rest, so some samples are motion
        movement = t.movement[k].copy()
        movement[N_CROP // 4 :] = True
        records.append(
            TrialRecord(
                t.name, t.rate, t.gyr[k], t.acc[k], t.mag[k], t.opt_quat[k], t.opt_pos[k], movement, groups=t.groups
            )
        )
    write_dataset(root, records, formats=("hdf5",), groups=[{"name": g.name} for g in dataset.groups])
    return root


@pytest.fixture
def cli_env(tiny_data, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("BROADBENCH_DATA", str(tiny_data))
    monkeypatch.setenv("BROADBENCH_BASE_URL", "http://127.0.0.1:9/")  # discard port: refused at once
    # Files a random command line may name: a folder, an empty file, junk, a foreign SQLite file.
    (tmp_path / "folder").mkdir()
    (tmp_path / "empty.hdf5").write_bytes(b"")
    (tmp_path / "junk.sqlite").write_bytes(b"\x00junk" * 300)
    (tmp_path / "junk.mat").write_bytes(b"MATLAB 5.0" + bytes(200))
    import sqlite3

    with sqlite3.connect(tmp_path / "foreign.sqlite") as db:
        db.execute("CREATE TABLE notes (text TEXT)")
    return tmp_path


def invoke(argv: list[str], capsys) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = run(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def assert_clean(rc: int, err: str, argv) -> None:
    assert rc in EXIT_CODES, (argv, rc, err)
    assert "Traceback" not in err, (argv, err)
    assert "internal error" not in err, (argv, err)  # a bug caught by the last resort is still a bug


# -- help, version, usage errors --------------------------------------------------------------------------------


@pytest.mark.parametrize("path", list(COMMANDS), ids=lambda p: " ".join(p) or "broadbench")
def test_help_of_every_verb(path, capsys):
    rc, out, err = invoke([*path, "--help"], capsys)
    assert rc == 0, err
    assert "Usage" in out and "Traceback" not in out + err


def test_version_and_bare_command(capsys):
    rc, out, _ = invoke(["--version"], capsys)
    assert rc == 0 and out.startswith("broadbench ")
    # A missing command is a usage error: the help is printed and the exit code is 2 (as click ≥ 8.2 does).
    for path in [[], ["data"], ["results"], ["prep"], ["plot"]]:
        rc, out, err = invoke(path, capsys)
        assert rc == 2 and "Usage" in out and not err.strip(), path


@pytest.mark.parametrize(
    "argv, says",
    [
        (["frobnicate"], "No such command"),
        (["data", "list", "--frame", "x"], "No such option"),
        (["search"], "Missing argument"),
        (["eval", "--frame", "up", "--estimates", "x.npz"], "Invalid value for '--frame'"),
        (["search", "madgwick", "--jobs", "x"], "Invalid value for '--jobs'"),
        (["search", "madgwick", "--bootstrap", "0"], "Invalid value for '--bootstrap'"),
        (["search", "madgwick", "--seed", "-1"], "Invalid value for '--seed'"),
        (["eval", "--estimates", "x.npz", "--heading-offset", "nan"], "not a finite number"),
        (["eval", "--estimates", "x.npz", "--heading-offset", "inf"], "not a finite number"),
        (["data", "check", "--gyr-range", "nan"], "not a finite number"),
        (["prep", "annotate", "t.hdf5", "--threshold", "-inf"], "not a finite number"),
        (["prep", "annotate", "t.hdf5", "--threshold", "-5"], "is not above zero"),
        (["prep", "annotate", "t.hdf5", "--min-rest", "-1"], "is below zero"),
        (["data", "check", "--gyr-range", "-1"], "is not above zero"),
        (["data", "check", "--spike-deg", "0"], "is not above zero"),
        (["report"], "Missing option"),
    ],
)
def test_usage_errors_are_one_line_exit_2(argv, says, cli_env, capsys):
    rc, _, err = invoke(argv, capsys)
    assert rc == 2 and says in err and "Traceback" not in err


@pytest.mark.parametrize(
    "argv, says",
    [
        (["eval", "madgwick", "-p", "beta=0.1", "-p", "beta=0.2"], "--param gives 'beta' twice"),
        (["compare", "madgwick", "mahony", "--param-a", "beta=1", "--param-a", "beta=2"], "--param-a gives 'beta'"),
        (["eval", "madgwick", "-p", "=0.1"], "is not NAME=NUMBER"),
        (["search", "madgwick", "--jobs", "0"], "jobs=0 is not a positive number of processes up to"),
        (["search", "madgwick", "--jobs", "100000"], "4 per CPU core) — e.g. 2 (option --jobs)"),
        (["search", "madgwick", "--timeout", "0"], "timeout_s=0.0 is not a positive number of seconds"),
        (["search", "madgwick", "--scheduler", "localhost"], "is not a scheduler address"),
        (["search", "madgwick", "--scheduler", "tcp://host:99999"], "8786 (option --scheduler)"),
        (["data", "verify", "--data", "absent"], "dataset folder not found"),
        (["data", "verify", "--data", "folder"], "no BROAD file to verify"),
        (["data", "fetch", "--base-url", "ftp:/x", "--data", "folder"], "is not an http(s):// or file:// URL"),
        (["search", "madgwick", "--grid", "beta=0:1:1e-9"], "1e+09 values, more than 1000000"),
        (["search", "madgwick", "--grid", "beta=log:0.01:1:99999999999"], "values, more than 1000000"),
        (["results", "list", "--store", "junk.sqlite"], "not a broadbench results store"),
        (["data", "list", "--trials", ",,"], "the selection ',,' names no trial"),
        (["data", "info", "\u00b2"], "no trial matches '\u00b2'"),  # a digit to str.isdigit, found by the property test
        (["search", "vqf", "--optimize", "--grid", "tauAcc=5"], "is a single value; --optimize searches between"),
        (["results", "list", "--store", "foreign.sqlite"], "not a broadbench results store (tables: notes)"),
    ],
)
def test_unclear_inputs_are_explicit_errors(argv, says, cli_env, capsys):
    rc, _, err = invoke(argv, capsys)
    assert rc == 2 and says in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_cell_limit_counts_before_building(cli_env, data_dir, capsys, monkeypatch):
    """501 × 401 settings (under the settings limit) × 30 trials is over the 5·10⁶-cell limit: refused from
    the count alone, before the grid is expanded."""

    def no_expansion(grid):
        raise AssertionError("grid expanded")

    monkeypatch.setattr("broadbench.execution.engine.expand_grid", no_expansion)
    argv = ["search", "mahony", "--grid", "Kp=0:2:0.004", "--grid", "Ki=0:0.04:0.0001", "--data", str(data_dir)]
    rc, _, err = invoke(argv, capsys)
    n = len(Dataset.open(data_dir).present)
    assert rc == 2 and f"200901 settings × {n} trials" in err and "--optimize" in err, err


PROPERTY = settings(
    max_examples=int(os.environ.get("BB_EXAMPLES", 150)),  # BB_EXAMPLES=1000 for a longer hunt
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

# -- the property test ----------------------------------------------------------------------------------------

_VALUES = st.sampled_from(
    [
        "",
        " ",
        "0",
        "1",
        "-1",
        "2",
        "1e309",
        "-0",
        "nan",
        "inf",
        "-inf",
        "x",
        "02",
        "2,24",
        "24-31",
        "99-1",
        "*magnet*",
        "group:disturbed",
        "group:nope",
        "madgwick",
        "madgwick@xio",
        "mahony@nope",
        "strapdown",
        "triad",
        "nope:nothing",
        "beta=0.1",
        "beta=nan",
        "beta=-5",
        "beta",
        "=",
        "beta=0:1:0",
        "beta=log:0:1:3",
        "tauAcc=1,2",
        "tcp://",
        "tcp://127.0.0.1:1",
        "enu",
        "NED",
        "total",
        "hdf5",
        "pdf,svg",
        "exe",
        "folder",
        "empty.hdf5",
        "junk.sqlite",
        "junk.mat",
        "foreign.sqlite",
        "absent/file.csv",
        "../../outside",
        "/",
        "out.png",
        "out.csv",
        "--",
        "-",
        "--help",
    ]
)


@st.composite
def argv_for(draw, verb: tuple[str, ...]):
    cmd = COMMANDS[verb]
    names = [o for p in cmd.params for o in p.opts if o.startswith("-")]
    token = st.one_of(
        _VALUES,
        st.sampled_from(names) if names else _VALUES,
        st.text(alphabet=st.characters(codec="utf-8", exclude_characters="\x00"), max_size=6),
        st.integers(-(10**12), 10**12).map(str),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
    )
    args = draw(st.lists(token, max_size=6))
    if draw(st.booleans()):  # a mutated valid prefix: a verb's own options in a shuffled order
        args = draw(st.permutations(args))
    return [*verb, *args]


@PROPERTY
@given(data=st.data())
def test_random_argument_lists_never_show_a_traceback(data, cli_env, capsys):
    verb = data.draw(st.sampled_from([(), *VERBS]), label="verb")
    argv = data.draw(argv_for(verb) if verb else st.lists(_VALUES, max_size=4), label="argv")
    rc, _, err = invoke(argv, capsys)
    assert_clean(rc, err, argv)


def _valid_lines(long: Path) -> list[list[str]]:
    """A valid command line of every verb (each runs in seconds on the cropped trials)."""
    trial = str(long / "data_hdf5" / "long.hdf5")
    return [
        ["eval", "madgwick", "--param", "beta=0.1", "--trials", "2", "--json"],
        ["eval", "--estimates", "est.npz", "--frame", "ned", "--heading-offset", "90"],
        ["search", "madgwick", "--grid", "beta=0.05,0.1", "--bootstrap", "10", "--store", "s.sqlite"],
        ["search", "vqf", "--optimize", "--budget", "3", "--bootstrap", "10", "--jobs", "2", "--store", "s.sqlite"],
        ["search", "vqf", "--optimize", "--budget", "1", "--bootstrap", "10", "--store", "s.sqlite"],  # found by it
        ["leaderboard", "madgwick", "strapdown", "--bootstrap", "10", "--store", "s.sqlite", "--json"],
        ["compare", "madgwick", "strapdown", "--param-a", "beta=0.1", "--store", "s.sqlite"],
        ["report", "-o", "rep", "--store", "s.sqlite", "--formats", "svg", "--bootstrap", "10"],
        ["results", "list", "--store", "s.sqlite"],
        ["results", "show", "madgwick", "--store", "s.sqlite", "--bootstrap", "10", "--per-trial"],
        ["results", "export", "out.csv", "--csv", "--store", "s.sqlite"],
        ["plot", "trial", "2", "madgwick", "-p", "beta=0.1", "-o", "t.png"],
        ["algorithms", "madgwick", "--json"],
        ["data", "list", "--trials", "2,28"],
        ["data", "info", "2", "--json"],
        ["data", "check", "2", "--gyr-range", "2000"],
        ["data", "stats", "28"],
        ["data", "fetch", "--trials", "2", "--data", "folder", "--format", "mat"],
        ["prep", "annotate", trial, "--threshold", "3", "--min-rest", "2", "-o", "ann.hdf5"],
        ["prep", "align", trial, "-o", "al.json"],
        ["prep", "sync", "imu.npz", "omc.npz", "--json"],
        ["prep", "build", "build.json", "-o", "built", "--format", "hdf5"],
    ]


@st.composite
def mutated(draw, lines: list[list[str]]):
    argv = list(draw(st.sampled_from(lines)))
    for _ in range(draw(st.integers(1, 3))):
        k = draw(st.integers(1, len(argv)))  # never the verb itself
        token = draw(st.one_of(_VALUES, st.floats(allow_nan=True, allow_infinity=True).map(repr)))
        how = draw(st.sampled_from(["replace", "insert", "delete", "repeat"]))
        if how == "replace" and k < len(argv):
            argv[k] = token
        elif how == "insert":
            argv.insert(k, token)
        elif how == "delete" and k < len(argv):
            del argv[k]
        elif how == "repeat" and k < len(argv) and argv[k].startswith("-"):
            argv[k + 1 : k + 1] = argv[k : k + 2]
    return argv


@pytest.fixture
def valid_lines(cli_env, tiny_data, trial02) -> list[list[str]]:
    t = Dataset.open(tiny_data).trials()
    np.savez(cli_env / "est.npz", **{x.name: x.opt_quat for x in t})
    # prep needs tens of seconds of motion: 45 s of trial 02 as raw recordings and as a BROAD-format trial.
    k = slice(0, int(45 * trial02.rate))
    imu = {"imu_gyr": trial02.gyr[k], "imu_acc": trial02.acc[k], "imu_mag": trial02.mag[k]}
    omc = {"opt_quat": trial02.opt_quat[k], "opt_pos": trial02.opt_pos[k]}
    np.savez(cli_env / "imu.npz", **imu, sampling_rate=trial02.rate)
    np.savez(cli_env / "omc.npz", **omc, sampling_rate=trial02.rate)
    record = TrialRecord("long", trial02.rate, *imu.values(), *omc.values(), trial02.movement[k])
    write_dataset(cli_env / "long", [record], formats=("hdf5",))
    (cli_env / "build.json").write_text(
        '{"alignment": {"imu": "imu.npz", "omc": "omc.npz"}, '
        '"trials": [{"name": "a", "imu": "imu.npz", "omc": "omc.npz", "groups": ["g"]}]}'
    )
    return _valid_lines(cli_env / "long")


@PROPERTY
@given(data=st.data())
def test_mutated_valid_command_lines_never_show_a_traceback(data, valid_lines, capsys):
    argv = data.draw(st.sampled_from(valid_lines) | mutated(valid_lines), label="argv")
    rc, _, err = invoke(argv, capsys)
    assert_clean(rc, err, argv)


@pytest.mark.parametrize(
    "argv, rc, says",
    [
        (["--version"], 0, ""),
        (["frobnicate"], 2, "No such command"),
        (["search", "madgwick", "--jobs", "x"], 2, "Invalid value"),
        (["eval", "--estimates", "junk.mat"], 2, "junk.mat"),
        (["results", "show", "madgwick", "--store", "foreign.sqlite"], 2, "not a broadbench results store"),
    ],
)
def test_subprocess_exit_codes_and_stderr(argv, rc, says, cli_env):
    """The installed entry point, as a shell sees it: exit code and stderr (no in-process shortcuts)."""
    exe = Path(sys.executable).with_name("broadbench")
    proc = subprocess.run(
        [str(exe), *argv], capture_output=True, text=True, timeout=120, env=os.environ.copy(), check=False
    )
    assert proc.returncode == rc, proc.stderr
    assert says in proc.stderr and "Traceback" not in proc.stderr


def test_debug_shows_the_traceback(cli_env, capsys):
    with pytest.raises(Exception, match="not a broadbench results store"):
        run(["--debug", "results", "list", "--store", "junk.sqlite"])


def test_crop_is_real_data(tiny_data):
    """The dataset the property test runs on loads and has motion to score."""
    trials = Dataset.open(tiny_data).trials()
    assert [t.n_samples for t in trials] == [N_CROP, N_CROP]
    assert all(np.count_nonzero(t.movement) > N_CROP // 2 for t in trials)


def test_valid_lines_run(valid_lines, capsys):
    """The seeds of the mutation test are valid: each exits 0 (so mutations start from working commands);
    `data fetch` meets the closed port and says so in one line."""
    failed = []
    for argv in valid_lines:
        rc, _, err = invoke(argv, capsys)
        if rc != (2 if argv[:2] == ["data", "fetch"] else 0):
            failed.append((argv, rc, err))
    assert not failed


def test_a_closed_pipe_ends_quietly(tmp_path):
    """`broadbench results export /dev/stdout --csv | head -c 10`: the stream is written as a stream (not
    replaced by a file), and the reader going away ends the run with exit 1 and nothing on stderr."""
    from broadbench.store import ResultsStore

    store = ResultsStore(tmp_path / "s.sqlite")
    n = 20_000
    store.put_block(
        "a",
        "v",
        "1",
        [{"x": float(i)} for i in range(n)],
        [("t", "h")],
        np.ones((n, 3)),
        ["ok"] * n,
        [""] * n,
        np.ones(n),
    )
    store.close()
    exe = Path(sys.executable).with_name("broadbench")
    argv = [str(exe), "results", "export", "/dev/stdout", "--csv", "--store", str(tmp_path / "s.sqlite")]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.read(10) == b"algorithm,"
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 1 and err == ""
    assert Path("/dev/stdout").is_symlink() or not Path("/dev/stdout").is_file()
