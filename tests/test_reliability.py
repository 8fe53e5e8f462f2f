"""Nothing lost, no wrong answer: atomic reports, the store's open path, writers that stay in their folder,
metadata of the wrong type, and a trial cache that cannot serve stale data. Each test is a class of bad
input from issue 12, run through the library and, where a user meets it, through the CLI."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import sqlite3
import struct
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from broadbench.cli.main import run
from broadbench.data import Dataset, load_trial
from broadbench.errors import DataError
from broadbench.prep.write import TrialRecord, write_dataset
from broadbench.store import Cell, ResultsStore
from broadbench.store.results import SCHEMA_VERSION
from conftest import synthetic_fields, write_broad_hdf5
from old_stores import as_schema_3

BROADBENCH = str(Path(sys.executable).with_name("broadbench"))


def digest(folder: Path) -> dict[str, str]:
    """Every file under a folder → SHA-256 of its bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def one_line_error(argv: list[str], capsys) -> str:
    capsys.readouterr()
    rc = run(argv)
    out, err = capsys.readouterr()
    assert rc == 2, (argv, rc, out, err)
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def small_store(tmp_path_factory, dataset) -> Path:
    """A store with the Madgwick paper grid and strapdown on two real trials."""
    path = tmp_path_factory.mktemp("store") / "s.sqlite"
    for algo in ("madgwick", "strapdown"):
        assert run(["search", algo, "--trials", "2,28", "--store", str(path), "--bootstrap", "20", "--json"]) == 0
    ResultsStore(path).close()
    with sqlite3.connect(path) as db:  # fold the WAL into the file, so byte surgery hits the real pages
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    return path


# -- 2: reports are written atomically ---------------------------------------------------------------------


def _report(store: Path, out: Path, *extra: str) -> list[str]:
    return ["report", "--store", str(store), "-o", str(out), "--formats", "svg", "--bootstrap", "20", *extra]


def test_report_failing_half_way_leaves_the_previous_one(small_store, tmp_path, capsys, monkeypatch):
    out = tmp_path / "report"
    assert run(_report(small_store, out)) == 0
    before = digest(out)
    assert "report.html" in before and any(k.startswith("figures/") for k in before)

    # Fails after the figures and tables are written: in the old in-place writer, half a new report.
    def fail(**_):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("broadbench.reports.build.render_html", fail)
    err = one_line_error(_report(small_store, out), capsys)
    assert "No space left on device" in err
    assert digest(out) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".report.")]  # no temporary folder left


def test_report_killed_half_way_leaves_the_previous_one(small_store, tmp_path):
    out = tmp_path / "report"
    subprocess.run([BROADBENCH, *_report(small_store, out)], check=True, capture_output=True)
    before = digest(out)
    proc = subprocess.Popen([BROADBENCH, *_report(small_store, out, "--formats", "svg,png,pdf")])
    deadline = time.monotonic() + 120
    # Killed once the new report has files in its temporary folder, i.e. in the middle of writing it.
    while time.monotonic() < deadline and not any(
        p.name.startswith(".report.new-") and any(p.rglob("*.svg")) for p in tmp_path.iterdir()
    ):
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert any(p.name.startswith(".report.new-") for p in tmp_path.iterdir()), "not killed half-way"
    assert digest(out) == before
    # The next run removes the killed run's leftovers and writes the new report.
    subprocess.run([BROADBENCH, *_report(small_store, out)], check=True, capture_output=True)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".report.")]
    assert (out / "report.html").is_file()


def test_report_never_replaces_what_is_not_a_report(small_store, tmp_path, capsys, monkeypatch):
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "thesis.tex").write_text("mine")
    assert "not a report" in one_line_error(_report(small_store, notes), capsys)
    (tmp_path / "file").write_text("x")
    assert "is not a folder" in one_line_error(_report(small_store, tmp_path / "file"), capsys)
    out = tmp_path / "report"
    assert run(_report(small_store, out)) == 0
    (out / "store-copy.sqlite").write_bytes(small_store.read_bytes())  # something a swap would lose
    assert "store-copy.sqlite" in one_line_error(_report(small_store, out), capsys)
    assert (out / "store-copy.sqlite").is_file()
    monkeypatch.chdir(out)
    assert "current folder" in one_line_error(_report(small_store, Path(".")), capsys)
    assert digest(notes) == {"thesis.tex": hashlib.sha256(b"mine").hexdigest()}


# -- 4: the store never gives a wrong answer -----------------------------------------------------------------


def _damaged(store: Path, tmp_path: Path, how: str) -> Path:
    bad = tmp_path / f"{how}.sqlite"
    data = bytearray(store.read_bytes())
    page = 4096
    if how == "truncated":
        data = data[: len(data) // 2 // page * page]
    else:  # flipped bytes in every page after the schema: b-tree headers and cells
        for start in range(2 * page, len(data), page):
            for k in (0, 5, 8, 100, 1000, 3000):
                data[start + k] ^= 0xA5
    bad.write_bytes(bytes(data))
    return bad


@pytest.mark.parametrize("how", ["truncated", "flipped"])
def test_damaged_store_is_refused_in_one_line(small_store, tmp_path, capsys, how):
    assert small_store.stat().st_size >= 4 * 4096, "store too small to damage its pages"
    bad = _damaged(small_store, tmp_path, how)
    before = bad.read_bytes()
    for argv in (
        ["results", "show", "madgwick", "--store", str(bad), "--bootstrap", "20"],
        ["results", "list", "--store", str(bad)],
        ["search", "madgwick", "--trials", "2,28", "--store", str(bad)],
    ):
        err = one_line_error(argv, capsys)
        assert "damaged" in err and "delete" not in err, err
    assert bad.read_bytes() == before  # refused before anything was written
    with pytest.raises(DataError, match="damaged"):
        ResultsStore(bad, read_only=True).entries()


def _ghost_store(path: Path, values: list[float]) -> None:
    """A store of one algorithm nobody has installed (no registry involved), one setting per value,
    folded into its main file so byte surgery hits the stored records."""
    store = ResultsStore(path)
    store.put(
        [
            Cell("ghost", "default", "1", {"k": float(k)}, "trial_07", "h" * 64, (v, 0.5, 0.25), "ok")
            for k, v in enumerate(values)
        ]
    )
    store.close()
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")


def _flip(path: Path, old: bytes, new: bytes, times: int = 1) -> None:
    data = path.read_bytes()
    assert data.count(old) == times, f"the value to damage must be stored {times} time(s)"
    path.write_bytes(data.replace(old, new))


@pytest.mark.parametrize("where", ["number", "text", "checksum"])
def test_a_flipped_byte_inside_a_stored_value_is_found_before_any_number(tmp_path, capsys, where):
    path = tmp_path / "s.sqlite"
    values = [1.2345678901234567, 2.5, 3.75]
    _ghost_store(path, values)
    assert run(["results", "show", "ghost", "--store", str(path), "--json"]) == 0  # intact: it reads
    capsys.readouterr()
    (stored,) = [r for r in ResultsStore(path).rows() if r["params"] == '{"k":0.0}']
    if where == "number":  # one bit of the mantissa: 1.2345678901234567 reads back as another valid number
        packed = struct.pack(">d", values[0])
        _flip(path, packed, packed[:-1] + bytes([packed[-1] ^ 0x01]))
    elif where == "text":  # still UTF-8, still a valid key in its place: another setting's numbers
        _flip(path, b'{"k":2.0}', b'{"k":9.0}', times=2)  # the setting's row and its entry in the key index
    else:
        with sqlite3.connect(path) as db:
            (checksum,) = db.execute("SELECT checksum FROM results WHERE params = ?", (stored["params"],)).fetchone()
        packed = struct.pack(">q", checksum)
        _flip(path, packed, bytes([packed[0] ^ 0x10]) + packed[1:])
    with sqlite3.connect(path) as db:  # the page check cannot see it: only the row checksum can
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"

    key = '{"k":9.0}' if where == "text" else '{"k":0.0}'  # the damaged row, named by what was read
    with pytest.raises(
        DataError, match=re.escape(f"1 result row(s) fail their checksum, first ghost:default {key} on trial_07")
    ):
        ResultsStore(path, read_only=True).load("ghost")
    with pytest.raises(DataError, match="checksum"):
        ResultsStore(path, read_only=True).rows()
    for argv in (
        ["results", "show", "ghost", "--store", str(path)],
        ["results", "export", "--csv", str(tmp_path / "out.csv"), "--store", str(path)],
        ["report", "--store", str(path), "-o", str(tmp_path / "report"), "--formats", "svg", "--bootstrap", "20"],
    ):
        err = one_line_error(argv, capsys)
        assert "damaged" in err and "checksum" in err and "delete" not in err, err
    assert not (tmp_path / "out.csv").exists() and not (tmp_path / "report").exists()


def test_a_schema_2_store_gains_checksums_that_then_guard_its_old_rows(tmp_path):
    path = tmp_path / "old.sqlite"
    _ghost_store(path, [1.2345678901234567, 2.5])
    as_schema_3(path)
    with sqlite3.connect(path) as db:  # what a version-2 store looked like
        db.executescript(
            "ALTER TABLE results DROP COLUMN checksum; UPDATE meta SET value = '2' WHERE key = 'schema_version';"
        )
    assert len(ResultsStore(path, read_only=True).rows()) == 2  # read only: read as it is, nothing to verify
    writable = ResultsStore(path)
    assert len(writable.rows()) == 2  # opened for writing: migrated
    writable.close()
    with sqlite3.connect(path) as db:
        assert db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == SCHEMA_VERSION
        assert db.execute("SELECT COUNT(*) FROM results WHERE checksum IS NULL").fetchone()[0] == 0
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    assert [r["total_rmse_deg"] for r in ResultsStore(path, read_only=True).rows()] == [1.2345678901234567, 2.5]
    packed = struct.pack(">d", 2.5)
    _flip(path, packed, struct.pack(">d", 2.75))
    with pytest.raises(DataError, match="checksum"):
        ResultsStore(path, read_only=True).load("ghost")


def test_foreign_sqlite_file_is_left_unchanged(tmp_path, capsys):
    foreign = tmp_path / "app.sqlite"
    with sqlite3.connect(foreign) as db:
        db.execute("CREATE TABLE contacts (name TEXT)")
        db.execute("INSERT INTO contacts VALUES ('ada')")
    before = foreign.read_bytes()
    err = one_line_error(["search", "madgwick", "--trials", "2", "--store", str(foreign)], capsys)
    assert "not a broadbench results store (tables: contacts)" in err and "delete" not in err
    assert foreign.read_bytes() == before
    assert not Path(f"{foreign}-wal").exists()


def _read_only_run(store: Path, argv: list[str]) -> subprocess.CompletedProcess:
    """Runs the CLI with the store's folder read-only for it: a read-only bind mount for root (to whom
    file modes mean nothing), the file and folder modes otherwise."""
    folder = store.parent
    if os.geteuid() == 0:
        script = f'mount --bind "{folder}" "{folder}" && mount -o remount,ro,bind "{folder}" && exec "$@"'
        cmd = ["unshare", "-m", "sh", "-c", script, "sh", BROADBENCH, *argv]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    mode = folder.stat().st_mode
    store.chmod(0o444)
    folder.chmod(0o555)
    try:
        return subprocess.run([BROADBENCH, *argv], capture_output=True, text=True, timeout=300, check=False)
    finally:
        folder.chmod(mode)
        store.chmod(0o644)


def test_read_only_store_is_read_without_writing(small_store, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    store = folder / "s.sqlite"
    shutil.copy(small_store, store)  # no -wal or -shm beside it: a reader that tried to write would need them
    before = digest(folder)
    probe = _read_only_run(store, ["results", "list", "--store", str(store), "--json"])
    assert probe.returncode == 0, probe.stderr
    assert {e["algorithm"] for e in json.loads(probe.stdout)} == {"madgwick", "strapdown"}
    show = _read_only_run(store, ["results", "show", "madgwick", "--store", str(store), "--json", "--bootstrap", "20"])
    assert show.returncode == 0, show.stderr
    assert json.loads(show.stdout)["tagp"]["params"]["beta"] > 0
    report = _read_only_run(store, _report(store, tmp_path / "report"))
    assert report.returncode == 0, report.stderr
    assert digest(folder) == before
    # Writing to it fails in one line that does not suggest deleting it.
    search = _read_only_run(store, ["search", "madgwick", "--grid", "beta=0.5", "--trials", "2", "--store", str(store)])
    assert search.returncode == 2 and search.stderr.startswith("error: "), search.stderr
    assert "Traceback" not in search.stderr and "delete" not in search.stderr
    assert digest(folder) == before


# -- 8: writers stay in their folder ---------------------------------------------------------------------


def _record(name: str, trial) -> TrialRecord:
    k = slice(0, 400)
    return TrialRecord(
        name,
        trial.rate,
        trial.gyr[k],
        trial.acc[k],
        trial.mag[k],
        trial.opt_quat[k],
        trial.opt_pos[k],
        trial.movement[k],
    )


@pytest.mark.parametrize(
    "names, says",
    [
        (["../escaped"], "is not a plain file name"),
        (["sub/dir"], "is not a plain file name"),
        ([".hidden"], "is not a plain file name"),
        ([""], "is not a plain file name"),
        (["/abs"], "is not a plain file name"),
        (["a", "b", "a"], "name the same file"),
        (["Trial", "trial"], "case-insensitive"),
    ],
)
def test_trial_names_that_escape_or_collide_are_refused(names, says, trial02, tmp_path):
    out = tmp_path / "deep" / "out"
    with pytest.raises(DataError, match=says):
        write_dataset(out, [_record(n, trial02) for n in names])
    assert not out.exists() and not (tmp_path / "deep" / "escaped.hdf5").exists()


def test_prep_build_checks_names_before_the_work(tmp_path, capsys):
    config = tmp_path / "build.json"
    trials = [{"name": "../x", "imu": "none.h5", "omc": "none.h5"}]
    config.write_text(json.dumps({"alignment": "none.json", "trials": trials}))
    assert "'../x' is not a plain file name" in one_line_error(["prep", "build", str(config), "-o", "out"], capsys)
    trials = [{"name": "a", "imu": "i.h5", "omc": "o.h5", "groups": "slow"}]
    config.write_text(json.dumps({"alignment": "none.json", "trials": trials}))
    assert "'groups' of trial 1 is str" in one_line_error(["prep", "build", str(config), "-o", "out"], capsys)
    assert not (tmp_path / "out").exists()


def test_written_files_have_the_usual_modes(trial02, small_store, tmp_path):
    old = os.umask(0o022)
    try:
        write_dataset(tmp_path / "ds", [_record("t", trial02)])
        assert run(_report(small_store, tmp_path / "rep")) == 0
        assert run(["results", "export", str(tmp_path / "rows.csv"), "--csv", "--store", str(small_store)]) == 0
        assert run(["results", "export", str(tmp_path / "rows.pq"), "--parquet", "--store", str(small_store)]) == 0
        assert run(["plot", "trial", "2", "madgwick", "-p", "beta=0.1", "-o", str(tmp_path / "plots" / "t.png")]) == 0
    finally:
        os.umask(old)
    written = list(tmp_path.rglob("*"))
    files = [p for p in written if p.is_file()]
    assert len(files) > 8
    assert {oct(p.stat().st_mode & 0o777) for p in files} == {"0o644"}
    assert {oct(p.stat().st_mode & 0o777) for p in written if p.is_dir()} == {"0o755"}
    assert not [p for p in written if ".tmp-" in p.name or ".new-" in p.name]


# -- 9: metadata of the wrong type --------------------------------------------------------------------------


def _dataset_with_index(tmp_path: Path, index: bytes | dict) -> Path:
    root = tmp_path / "ds"
    root.mkdir(exist_ok=True)
    raw = index if isinstance(index, bytes) else json.dumps(index).encode()
    (root / "trials.json").write_bytes(raw)
    return root


@pytest.mark.parametrize(
    "index, says",
    [
        ('{"trials": {"t": {"description": "Stra\xdfe"}}}'.encode("latin-1"), "not UTF-8 text (byte 0xdf"),
        ({"trials": {"t": {"groups": "slow"}}}, "'trials.t.groups' is str 'slow', expected a list"),
        ({"trials": {"t": ["slow"]}}, "'trials.t' is list"),
        ({"trials": ["t"]}, "'trials' is list"),
        ({"trials": {}, "groups": "slow"}, "'groups' is str"),
        ({"trials": {}, "groups": [{"name": "g", "level": "1"}]}, "'groups[0].level' is str"),
        ({"trials": {"t": {"description": 3}}}, "'trials.t.description' is int"),
        ({"trials": {"../t": {}}}, "'../t' is not a plain file name"),
        ([1, 2], "'trials.json' is list"),
    ],
)
def test_trials_json_of_the_wrong_type(index, says, tmp_path, capsys):
    root = _dataset_with_index(tmp_path, index)
    with pytest.raises(DataError, match=None) as e:
        Dataset.open(root)
    assert says in str(e.value) and "trials.json" in str(e.value)
    assert says in one_line_error(["data", "list", "--data", str(root)], capsys)


def _h5(path: Path, edit) -> Path:
    write_broad_hdf5(path, synthetic_fields())
    with h5py.File(path, "a") as f:
        edit(f)
    return path


def _replace(name, value):
    def edit(f):
        del f[name]
        f[name] = value

    return edit


def _group(name):
    def edit(f):
        del f[name]
        f.create_group(name).create_dataset("x", data=[1.0])

    return edit


def _rate(value):
    def edit(f):
        f.attrs["sampling_rate"] = value

    return edit


@pytest.mark.parametrize(
    "edit, says",
    [
        (_group("imu_gyr"), "field 'imu_gyr' is an HDF5 group, expected a dataset"),
        (_rate(""), "field 'sampling_rate' is '' (dtype"),
        (_rate("fast"), "field 'sampling_rate' is 'fast'"),
        (_rate(np.array([100.0, 200.0])), "field 'sampling_rate' is 2 values"),
        (_rate(np.zeros(0)), "field 'sampling_rate' is 0 values"),
        (_rate(0.0), "outside 1–100000 Hz"),
        (_rate(1e9), "outside 1–100000 Hz"),
        (_rate(np.nan), "outside 1–100000 Hz"),
        (_replace("imu_acc", np.zeros((200, 3), complex)), "field 'imu_acc' has dtype complex128"),
        (_replace("opt_quat", np.array([b"abcd"] * 200)), "field 'opt_quat' has shape (200,)"),
    ],
)
def test_hdf5_fields_of_the_wrong_type(edit, says, tmp_path):
    path = _h5(tmp_path / "t.hdf5", edit)
    with pytest.raises(DataError) as e:
        load_trial(path)
    assert says in str(e.value) and str(path) in str(e.value)


def test_zero_length_trial(tmp_path):
    fields = {k: v[:0] for k, v in synthetic_fields().items()}
    path = write_broad_hdf5(tmp_path / "t.hdf5", fields)
    with pytest.raises(DataError, match="the trial has no samples"):
        load_trial(path)


def test_mat_files_empty_and_v73(tmp_path):
    empty = tmp_path / "empty.mat"
    empty.write_bytes(b"")
    with pytest.raises(DataError, match=r"empty\.mat: empty file \(0 bytes\)"):
        load_trial(empty)
    # MATLAB's -v7.3 format: a 512-byte MAT header in front of an HDF5 file.
    v73 = tmp_path / "v73.mat"
    h5 = write_broad_hdf5(tmp_path / "body.h5", synthetic_fields())
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 ."
    v73.write_bytes(header.ljust(116) + bytes(8) + b"\x00\x02IM" + bytes(384) + h5.read_bytes()[512:])
    with pytest.raises(DataError, match=r"MAT v7\.3 .* use the HDF5 copy .* save\(\.\.\., '-v7'\)"):
        load_trial(v73)


def test_raw_recording_fields_of_the_wrong_type(trial02, tmp_path, capsys):
    k = slice(0, 300)
    good = {"imu_gyr": trial02.gyr[k], "imu_acc": trial02.acc[k], "imu_mag": trial02.mag[k]}
    omc = tmp_path / "omc.npz"
    np.savez(omc, opt_quat=trial02.opt_quat[k], opt_pos=trial02.opt_pos[k], sampling_rate=trial02.rate)
    cases = [
        ({**good, "sampling_rate": "fast"}, "field 'sampling_rate' is 'fast'"),
        ({**good, "sampling_rate": 0.001}, "outside 1–100000 Hz"),
        ({**good, "imu_gyr": trial02.gyr[k].astype(complex), "sampling_rate": 100.0}, "has dtype complex128"),
        ({**good, "imu_gyr": np.array([["a"] * 3] * 300), "sampling_rate": 100.0}, "has dtype <U1"),
    ]
    for fields, says in cases:
        imu = tmp_path / "imu.npz"
        np.savez(imu, **fields)
        err = one_line_error(["prep", "sync", str(imu), str(omc)], capsys)
        assert says in err and "imu.npz" in err, err


# -- 11: the trial cache cannot serve stale data -----------------------------------------------------------


def test_cache_detects_same_size_same_mtime_replacement(tmp_path, monkeypatch):
    monkeypatch.setenv("BROADBENCH_CACHE", str(tmp_path / "cache"))
    path = write_broad_hdf5(tmp_path / "t.hdf5", synthetic_fields(seed=0))
    first = load_trial(path)
    assert load_trial(path).file_hash == first.file_hash and any((tmp_path / "cache").iterdir())  # cached
    st = path.stat()
    other = write_broad_hdf5(tmp_path / "other.hdf5", synthetic_fields(seed=1))
    assert other.stat().st_size == st.st_size
    # Same bytes count, written in place, the modification time put back: what cp -p or a sync tool leaves.
    with open(path, "r+b") as f:
        f.write(other.read_bytes())
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert (path.stat().st_size, path.stat().st_mtime_ns) == (st.st_size, st.st_mtime_ns)
    second = load_trial(path)
    assert second.file_hash == hashlib.sha256(path.read_bytes()).hexdigest() != first.file_hash
    np.testing.assert_array_equal(second.gyr, load_trial(other).gyr)


def test_sync_without_rotation_is_not_identifiable(trial02, tmp_path, capsys):
    """The first seconds of trial 02 are rest: a sync on them used to print an offset fitted to noise."""
    rest = slice(0, int(8 * trial02.rate))
    assert np.degrees(np.linalg.norm(trial02.gyr[rest], axis=1)).max() < 5  # really at rest
    n = int(30 * trial02.rate)
    gyr = np.tile(trial02.gyr[rest], (4, 1))[:n]
    imu, omc = tmp_path / "imu.npz", tmp_path / "omc.npz"
    np.savez(imu, imu_gyr=gyr, imu_acc=trial02.acc[:n], imu_mag=trial02.mag[:n], sampling_rate=trial02.rate)
    np.savez(omc, opt_quat=trial02.opt_quat[:n], opt_pos=trial02.opt_pos[:n], sampling_rate=trial02.rate)
    err = one_line_error(["prep", "sync", str(imu), str(omc)], capsys)
    assert "the time offset is not identifiable: the IMU recording has no rotation" in err


def test_trial_without_scored_sample_is_explicit(trial02, tmp_path, capsys):
    """No motion, or no ground truth in motion: eval refuses with the reason (no NaN mean); a search stores the
    cells as failed with it (no NaN TAGP), and --json holds no bare NaN."""
    k = slice(0, 2000)
    base = [trial02.gyr[k], trial02.acc[k], trial02.mag[k], trial02.opt_quat[k], trial02.opt_pos[k]]
    still = TrialRecord("still", trial02.rate, *base, np.zeros(2000, bool))
    lost = trial02.opt_quat[k].copy()
    lost[500:] = np.nan
    movement = np.zeros(2000, bool)
    movement[500:] = True
    blind = TrialRecord("blind", trial02.rate, *base[:3], lost, base[4], movement)
    fine = TrialRecord("fine", trial02.rate, *base, np.ones(2000, bool))
    write_dataset(tmp_path / "ds", [still, blind, fine], formats=("hdf5",))
    data = ["--data", str(tmp_path / "ds")]
    assert "trial still has no motion sample" in one_line_error(["eval", "madgwick", *data], capsys)
    err = one_line_error(["eval", "strapdown", "--trials", "blind", *data], capsys)
    assert "trial blind has no ground truth (opt_quat is NaN) in any motion sample" in err
    capsys.readouterr()
    assert (
        run(["search", "madgwick", "--grid", "beta=0.1,0.2", "--store", str(tmp_path / "s.sqlite"), "--json", *data])
        == 0
    )
    out = capsys.readouterr().out
    assert ": NaN" not in out and "Infinity" not in out
    s = json.loads(out)
    assert s["tagp"]["total_rmse_deg"] > 0 and s["tagp"]["n_failed"] == 2
    reasons = {f["trial"]: f["reason"] for f in s["failures"]}
    assert reasons["still"].startswith("no scored sample") and reasons["blind"].startswith("no scored sample")
