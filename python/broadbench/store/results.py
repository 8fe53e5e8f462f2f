"""SQLite implementation of the results store (see :mod:`broadbench.store`)."""

from __future__ import annotations

import csv
import functools
import itertools
import json
import os
import sqlite3
import time
import urllib.parse
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from broadbench import N_TRIALS_TOTAL
from broadbench.atomic import atomic_write
from broadbench.data.dataset import Group
from broadbench.errors import DataError, SelectionError
from broadbench.results import MISSING, OK, GridResult
from broadbench.store.meta import AlgorithmInfo, inferred

DEFAULT_STORE = "broadbench-results.sqlite"
SCHEMA_VERSION = "4"
"""2 added the ``algorithms`` (metadata per version) and ``runs`` tables, 3 a checksum per result row, 4
keys result rows by setting and trial ids (a third of the bytes: the write of a 123 000-cell grid costs
half). An older store opened for writing gains them and keeps every row (rows older than 3 get their
checksums then)."""
_MIGRATES_FROM = ("1", "2", "3")
BUSY_TIMEOUT_S = 120.0
COLUMNS = (
    "algorithm",
    "variant",
    "version",
    "params",
    "trial",
    "file_hash",
    "total_rmse_deg",
    "heading_rmse_deg",
    "inclination_rmse_deg",
    "status",
    "reason",
    "runtime_s",
    "created_at",
)

_SCHEMA = """
CREATE TABLE IF NOT EXISTS settings (
    id INTEGER PRIMARY KEY, algorithm TEXT NOT NULL, variant TEXT NOT NULL, version TEXT NOT NULL,
    params TEXT NOT NULL, UNIQUE (algorithm, variant, version, params)
);
CREATE TABLE IF NOT EXISTS trials (
    id INTEGER PRIMARY KEY, name TEXT NOT NULL, file_hash TEXT NOT NULL, groups TEXT NOT NULL DEFAULT '[]',
    path TEXT NOT NULL DEFAULT '', UNIQUE (name, file_hash)
);
CREATE TABLE IF NOT EXISTS cells (
    setting INTEGER NOT NULL REFERENCES settings (id), trial INTEGER NOT NULL REFERENCES trials (id),
    total_rmse_deg REAL, heading_rmse_deg REAL, inclination_rmse_deg REAL, runtime_s REAL,
    status TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '', created_at REAL NOT NULL, checksum INTEGER,
    PRIMARY KEY (setting, trial)
) WITHOUT ROWID;
CREATE VIEW IF NOT EXISTS results AS SELECT
    s.algorithm, s.variant, s.version, s.params, t.name AS trial, t.file_hash, c.total_rmse_deg,
    c.heading_rmse_deg, c.inclination_rmse_deg, c.status, c.reason, c.runtime_s, c.created_at, c.checksum
    FROM cells c JOIN settings s ON s.id = c.setting JOIN trials t ON t.id = c.trial;
CREATE TABLE IF NOT EXISTS groups (
    name TEXT PRIMARY KEY, level INTEGER NOT NULL, category TEXT NOT NULL, position INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS algorithms (
    name TEXT NOT NULL, version TEXT NOT NULL, info TEXT NOT NULL, PRIMARY KEY (name, version)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT, algorithm TEXT NOT NULL, variant TEXT NOT NULL, version TEXT NOT NULL,
    mode TEXT NOT NULL, settings TEXT NOT NULL, trials TEXT NOT NULL, created_at REAL NOT NULL
);
"""
"""Result rows live in ``cells``, keyed by ids of ``settings`` and ``trials``; every query reads them through
the ``results`` view, whose columns are :data:`COLUMNS` (and the checksum), as the table of schema 3 was."""


# The runtime (4th value column) goes before the status.
_INSERT_CELLS = "INSERT OR REPLACE INTO cells VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"

_CLEAN = "instr(trial, '~') = 0"
"""Rows of clean trials: a perturbed trial's name carries ``~`` (:data:`broadbench.perturb.SEP`); its
rows are robustness results (:mod:`broadbench.robustness`), never part of an algorithm's clean grid."""


def canonical_params(values: dict[str, float]) -> str:
    """The store key of a setting: sorted names, floats in their shortest round-trip form."""
    items = tuple(values.items())
    # One run asks for each setting's key in several layers (search, lookup, chunking, store writes, its
    # run record): remembered by value. 0.0 and -0.0 are equal values with different keys: never cached.
    return _key_of(items) if 0.0 in values.values() else _remembered_key_of(items)


_KEY_ENCODER = json.JSONEncoder(sort_keys=True, separators=(",", ":"))


def _key_of(items: tuple) -> str:
    return _KEY_ENCODER.encode({k: float(v) for k, v in items})


_remembered_key_of = functools.lru_cache(maxsize=1 << 16)(_key_of)


@dataclass(frozen=True)
class Cell:
    """One evaluated (setting, trial) cell as stored."""

    algorithm: str
    variant: str
    version: str
    params: dict[str, float]
    trial: str
    file_hash: str
    rmse_deg: tuple[float, float, float]
    status: str
    reason: str = ""
    runtime_s: float = float("nan")


@dataclass(frozen=True)
class StoreEntry:
    algorithm: str
    variant: str
    version: str
    n_settings: int
    n_trials: int
    n_rows: int
    n_failed: int
    label: str = ""
    kind: str = ""
    dims: str = ""
    recorded: bool = True  # the store holds this version's metadata (else inferred from its rows)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class StoredRun:
    """One search as the store remembers it: which settings it evaluated on which trials."""

    id: int
    algorithm: str
    variant: str
    version: str
    mode: str
    settings: list[dict[str, float]]
    trials: list[tuple[str, str]]  # (name, file hash)
    created_at: float


def _num(v: float) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


class ResultsStore:
    """A results database file; opened on first use, one connection per process."""

    def __init__(self, path: str | os.PathLike = DEFAULT_STORE, *, read_only: bool = False):
        self.path = Path(path)
        self.read_only = read_only
        """Opened without ever writing (the file may sit on a read-only medium); writes then fail."""
        self._db: sqlite3.Connection | None = None
        self._pid: int | None = None
        self._checksums = True  # set on open: False for a store older than schema 3 read without migrating

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.path)!r})"

    # -- connection -----------------------------------------------------------------------------
    def _conn(self) -> sqlite3.Connection:
        if self._db is None or self._pid != os.getpid():  # a forked child must not share the parent's handle
            self._db, self._pid = self._open(), os.getpid()
        return self._db

    def _open(self) -> sqlite3.Connection:
        """Connects, checks the file is an intact store of this schema, and only then writes (WAL mode,
        the schema of a new store): a damaged or foreign file is refused before anything touches it."""
        where = str(self.path)
        if self.read_only and not self.path.is_file():
            raise DataError("results store not found", where=where, hint="give the --store PATH of a search")
        if not self.read_only and not self.path.parent.exists():
            raise DataError(
                "folder of the results store does not exist", where=where, hint="create it or give another --store PATH"
            )
        try:
            db = self._connect()
            # Every page is read once (0.6 s per 100 MB on a loaded 2-core machine): damaged pages are found here,
            # not later as a TAGP silently computed from the rows that could still be read.
            problems = [r[0] for r in db.execute("PRAGMA quick_check(3)").fetchall()]
            if problems != ["ok"]:
                raise _QuickCheckFailed("; ".join(problems))
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type IN ('table', 'view')")}
        except sqlite3.OperationalError as e:  # locked, unreadable, or a read-only medium opened for writing
            raise DataError(
                f"cannot open the results store ({e})",
                where=where,
                hint="check its permissions; on a read-only medium only results list/show and report can read it",
            ) from None
        except (sqlite3.DatabaseError, _QuickCheckFailed) as e:
            text = " ".join(str(e).split())[:200]
            if isinstance(e, _QuickCheckFailed) or "malformed" in text:
                raise _damaged(where, text) from None
            raise DataError(
                f"not a broadbench results store ({text})",
                where=where,
                hint="nothing was read from it or written to it; give another --store PATH",
            ) from None
        if tables and not {"results", "meta"} <= tables:
            raise DataError(
                f"an SQLite file that is not a broadbench results store (tables: {', '.join(sorted(tables)[:5])})",
                where=where,
                hint="left unchanged; give another --store PATH",
            )
        if not tables and self.read_only:
            raise DataError("results store is empty", where=where, hint="run `broadbench search` with this --store")
        try:
            if not self.read_only:
                db.execute("PRAGMA journal_mode = WAL")
                # NORMAL in WAL mode: a committed transaction survives a killed process (not a power cut).
                db.execute("PRAGMA synchronous = NORMAL")
                with _transaction(db):
                    if not tables or _schema_version(db) in _MIGRATES_FROM:
                        if tables:
                            _migrate(db)
                        else:
                            _create_schema(db)
                        db.execute("INSERT OR REPLACE INTO meta VALUES ('schema_version', ?)", (SCHEMA_VERSION,))
            version = _schema_version(db)
        except sqlite3.OperationalError as e:
            raise DataError(
                f"cannot write the results store ({e})",
                where=where,
                hint="give a writable --store PATH (results list/show and report only read it)",
            ) from None
        self._checksums = _has_checksums(db)  # read only, a store older than schema 3 has none to verify
        # Read only, an older store is read as it is (its missing tables read as empty).
        if version != SCHEMA_VERSION and not (self.read_only and version in _MIGRATES_FROM):
            raise DataError(
                f"results store has schema version {version}, this broadbench writes {SCHEMA_VERSION}",
                where=where,
                hint="use a new --store PATH",
            )
        return db

    def _connect(self) -> sqlite3.Connection:
        if not self.read_only:
            db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        else:
            uri = "file:" + urllib.parse.quote(str(self.path.absolute()))
            try:
                db = sqlite3.connect(uri + "?mode=ro", uri=True, timeout=BUSY_TIMEOUT_S, isolation_level=None)
                db.execute("SELECT 1 FROM sqlite_master LIMIT 1").fetchall()
            except sqlite3.OperationalError:
                # A WAL store in a folder this process cannot write has no -shm to share: read it as a snapshot.
                db = sqlite3.connect(uri + "?immutable=1", uri=True, isolation_level=None)
        db.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
        return db

    @property
    def _verified(self) -> bool:
        """Whether rows carry checksums to verify, known once the store is open (a store older than
        schema 3 read without migrating has none)."""
        self._conn()
        return self._checksums

    def close(self) -> None:
        if self._db is not None and self._pid == os.getpid():
            self._db.close()
        self._db = None

    # -- writing ----------------------------------------------------------------------------------
    def put(self, cells: Iterable[Cell]) -> int:
        """Writes cells in one transaction (all or nothing); returns how many."""
        now = time.time()
        cells = list(cells)
        settings = [(c.algorithm, c.variant, c.version, canonical_params(c.params)) for c in cells]
        trials = [(c.trial, c.file_hash) for c in cells]
        values = [(*map(_num, c.rmse_deg), c.status, c.reason, _num(c.runtime_s)) for c in cells]  # COLUMNS order
        if values:
            rows = [(*s, *t, *v, now) for s, t, v in zip(settings, trials, values, strict=True)]
            sums = _row_checksums(list(zip(*rows, strict=True))).tolist()
            distinct_settings, distinct_trials = list(dict.fromkeys(settings)), list(dict.fromkeys(trials))
            db = self._conn()
            with _transaction(db):
                setting_id = dict(zip(distinct_settings, _ids(db, "settings", distinct_settings), strict=True))
                trial_id = dict(zip(distinct_trials, _ids(db, "trials", distinct_trials), strict=True))
                db.executemany(
                    _INSERT_CELLS,  # the runtime before the status
                    [
                        (setting_id[s], trial_id[t], *v[:3], v[5], v[3], v[4], now, c)
                        for s, t, v, c in zip(settings, trials, values, sums, strict=True)
                    ],
                )
        return len(values)

    def put_block(
        self,
        algorithm: str,
        variant: str,
        version: str,
        settings: Sequence[dict[str, float]],
        trials: Sequence[tuple[str, str]],
        rmse_deg,
        status: Sequence[str],
        reason: Sequence[str],
        runtime_s,
    ) -> int:
        """Writes settings x (trial name, file hash) cells, row-major, in one transaction: what
        :meth:`put` does for a whole chunk, without building a :class:`Cell` per cell."""
        n_s, n_t = len(settings), len(trials)
        if not n_s * n_t:
            return 0
        values = np.column_stack(
            [np.asarray(rmse_deg, dtype=float).reshape(-1, 3), np.asarray(runtime_s, dtype=float).reshape(-1)]
        )
        # SQLite stores a bound NaN as NULL, so non-finite values need no per-cell test in Python.
        values[~np.isfinite(values)] = np.nan
        keys = [canonical_params(s) for s in settings]
        trial_keys = [(name, file_hash) for name, file_hash in trials]
        now = time.time()
        # Row-major checksums, computed before the write lock is taken: the key and trial columns repeat per
        # setting and per trial, so their text sums are taken once each.
        si, tj = np.repeat(np.arange(n_s), n_t), np.tile(np.arange(n_t), n_s)
        sums = _row_checksums(
            [
                algorithm,
                variant,
                version,
                _text_sums(keys)[si],
                *(_text_sums([t[k] for t in trial_keys])[tj] for k in (0, 1)),
                *values[:, :3].T,
                status,
                reason,
                values[:, 3],
                now,
            ]
        )
        db = self._conn()
        with _transaction(db):
            setting_ids = np.array(_ids(db, "settings", [(algorithm, variant, version, k) for k in keys]))
            trial_ids = np.array(_ids(db, "trials", trial_keys))
            # Rows in primary-key order: SQLite then appends to the same B-tree pages (~25 % less work).
            by_setting = np.repeat(np.argsort(setting_ids, kind="stable"), n_t)
            by_trial = np.tile(np.argsort(trial_ids, kind="stable"), n_s)
            cells = by_setting * n_t + by_trial
            rows = zip(
                setting_ids[by_setting].tolist(),
                trial_ids[by_trial].tolist(),
                *values[cells].T.tolist(),
                *(np.array(column, dtype=object)[cells].tolist() for column in (status, reason)),
                itertools.repeat(now),
                sums[cells].tolist(),
            )
            db.executemany(_INSERT_CELLS, rows)
        return int(cells.size)

    def record_dataset(
        self, trials: Sequence, groups: Sequence[Group] = (), n_trials_total: int = N_TRIALS_TOTAL
    ) -> None:
        """Remembers trial groups, the dataset's group list and size, so loading needs no dataset."""
        db = self._conn()
        with _transaction(db):
            db.executemany(
                "INSERT INTO trials (name, file_hash, groups, path) VALUES (?, ?, ?, ?) ON CONFLICT (name, file_hash) "
                "DO UPDATE SET groups = excluded.groups, path = excluded.path",  # its id stays: rows refer to it
                [(t.name, t.file_hash, json.dumps(list(t.groups)), str(t.path or "")) for t in trials],
            )
            if groups:
                db.executemany(
                    "INSERT OR REPLACE INTO groups VALUES (?, ?, ?, ?)",
                    [(g.name, g.level, g.category, i) for i, g in enumerate(groups)],
                )
            db.execute("INSERT OR REPLACE INTO meta VALUES ('n_trials_total', ?)", (str(n_trials_total),))

    def record_algorithm(self, info: AlgorithmInfo) -> None:
        """Keeps an algorithm version's metadata with its results (rewritten whenever it is written)."""
        db = self._conn()
        with _transaction(db):
            db.execute("INSERT OR REPLACE INTO algorithms VALUES (?, ?, ?)", (info.name, info.version, info.dumps()))

    def record_run(
        self, algorithm: str, variant: str, version: str, mode: str, settings: Sequence[dict], trials: Sequence
    ) -> int:
        """Remembers one search (its settings on its trials) and returns its id, by which it can be named."""
        db = self._conn()
        with _transaction(db):
            cursor = db.execute(
                "INSERT INTO runs (algorithm, variant, version, mode, settings, trials, created_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    algorithm,
                    variant,
                    version,
                    mode,
                    json.dumps([canonical_params(s) for s in settings]),
                    json.dumps([[t.name, t.file_hash] for t in trials]),
                    time.time(),
                ),
            )
        assert cursor.lastrowid is not None  # an INSERT into a rowid table always has one
        return cursor.lastrowid

    def run(self, run_id: int) -> StoredRun:
        has_runs = self._has_table("runs")
        row = self._conn().execute("SELECT * FROM runs WHERE id = ?", (int(run_id),)).fetchone() if has_runs else None
        if row is None:
            last = self._conn().execute("SELECT MAX(id) FROM runs").fetchone()[0] if has_runs else None
            raise SelectionError(
                f"no search run {run_id} in {self.path}",
                hint=f"runs are numbered 1 to {last} (`broadbench results runs`)" if last else "run a search first",
            )
        return _stored_run(row)

    def runs(self, algorithm: str | None = None) -> list[StoredRun]:
        if not self._has_table("runs"):
            return []
        sql, args = "SELECT * FROM runs", []
        if algorithm:
            sql, args = sql + " WHERE algorithm = ?", [algorithm]
        return [_stored_run(r) for r in self._conn().execute(sql + " ORDER BY id", args).fetchall()]

    def algorithm_info(self, algorithm: str, version: str) -> AlgorithmInfo:
        """The stored metadata of one algorithm version. A store written before it kept metadata has
        none: then the installed algorithm of the same version (the version key says it is the same
        one), else what its rows say (:func:`~broadbench.store.meta.inferred`)."""
        db = self._conn()
        row = (
            db.execute("SELECT info FROM algorithms WHERE name=? AND version=?", (algorithm, version)).fetchone()
            if self._has_table("algorithms")
            else None
        )
        if row is not None:
            return AlgorithmInfo.from_json(json.loads(row[0]))
        registered = _registered(algorithm)
        if registered is not None and registered.version == version:
            return replace(AlgorithmInfo.of(registered), recorded=False)
        variants = [
            v
            for (v,) in db.execute(
                "SELECT DISTINCT variant FROM results WHERE algorithm=? AND version=? ORDER BY variant",
                (algorithm, version),
            )
        ]
        one = db.execute("SELECT params FROM results WHERE algorithm=? AND version=? LIMIT 1", (algorithm, version))
        names = [list(json.loads(p)) for (p,) in one.fetchall()]
        return inferred(algorithm, version, variants or ["default"], names[0] if names else [])

    # -- reading ----------------------------------------------------------------------------------
    def lookup(
        self, algorithm: str, variant: str, version: str, settings: list[dict[str, float]], trials: Sequence
    ) -> GridResult:
        """The stored cells of exactly these settings x trials (keyed by each trial's file hash);
        absent cells have status ``missing``."""
        keys_in_order = [canonical_params(s) for s in settings]
        index = {k: i for i, k in enumerate(keys_in_order)}
        columns = {(t.name, t.file_hash): j for j, t in enumerate(trials)}
        rmse = np.full((len(settings), len(trials), 3), np.nan)
        status = np.empty((len(settings), len(trials)), dtype=object)
        status.fill(MISSING)  # np.full takes a slow casting path for objects: ~10x this on a full grid
        runtime = np.full(status.shape, np.nan)
        reasons: dict[tuple[int, int], str] = {}
        names = sorted({t.name for t in trials})
        # A few settings (an optimiser step) are fetched by key; a whole grid in one scan.
        keys = sorted(index) if len(index) <= 200 else None
        hits = [
            (i, j, row)
            for row in self._select(algorithm, variant, version, names, keys)
            if (i := index.get(row[0])) is not None and (j := columns.get((row[1], row[2]))) is not None
        ]
        if hits:
            # Whole columns at once (a grid has ~10⁵ rows); None (NULL) becomes NaN.
            ii, jj = np.array([h[0] for h in hits]), np.array([h[1] for h in hits])
            values = np.array([h[2][3:7] for h in hits], dtype=float)
            statuses = [h[2][7] for h in hits]
            if self._verified:  # the rows used, each key and trial summed once rather than per row
                texts = [
                    _text_sums(keys_in_order)[ii],
                    _text_sums([t.name for t in trials])[jj],
                    _text_sums([t.file_hash for t in trials])[jj],
                ]
                numbers, reasons_read = [*values[:, :3].T], [h[2][8] for h in hits]
                row_columns = [algorithm, variant, version, *texts, *numbers, statuses, reasons_read, values[:, 3]]
                _check_rows(
                    str(self.path),
                    [*row_columns, [h[2][9] for h in hits]],
                    [h[2][10] for h in hits],
                    [(h[2][0], h[2][1]) for h in hits],
                )
            rmse[ii, jj], runtime[ii, jj] = values[:, :3], values[:, 3]
            status[ii, jj] = np.array(statuses, dtype=object)
            reasons.update(((i, j), row[8]) for i, j, row in hits if row[7] != OK)
        return GridResult(
            algorithm,
            variant,
            [dict(s) for s in settings],
            [t.name for t in trials],
            rmse,
            status,
            reasons,
            runtime,
            version=version,
            trial_groups={t.name: tuple(t.groups) for t in trials},
            n_trials_total=self.n_trials_total(),
        )

    def load(
        self, algorithm: str, variant: str | None = None, *, version: str | None = None, trials: Sequence | None = None
    ) -> GridResult:
        """Everything stored for one algorithm variant: all its settings x all its trials, or x the given
        ``trials`` (objects with ``name``, ``file_hash``, ``groups``: the settings stored on any of them).

        The version defaults to the registered algorithm's current one (else the newest stored);
        a trial stored with several file hashes counts with its newest. Parameters come in the order
        the stored metadata declares.
        """
        variant, version = self._resolve(algorithm, variant, version)
        db = self._conn()
        if trials is None:
            newest = db.execute(
                "SELECT trial, file_hash FROM results WHERE algorithm=? AND variant=? AND version=? "
                f"AND {_CLEAN} GROUP BY trial, file_hash ORDER BY MAX(created_at)",
                (algorithm, variant, version),
            ).fetchall()
            hashes = dict(newest)  # later (newer) rows overwrite older hashes of the same trial
            trials = self.stored_trials(sorted(hashes.items()))
        keys = sorted({(t.name, t.file_hash) for t in trials})
        rows = (
            db.execute(
                f"SELECT DISTINCT params FROM results WHERE algorithm=? AND variant=? AND version=? AND {_CLEAN} "
                f"AND (trial, file_hash) IN (VALUES {','.join(['(?, ?)'] * len(keys))})",
                (algorithm, variant, version, *(x for k in keys for x in k)),
            ).fetchall()
            if keys
            else []
        )
        info = self.algorithm_info(algorithm, version)
        settings = sorted((info.ordered(json.loads(p)) for (p,) in rows), key=lambda s: tuple(s.values()))
        return self.lookup(algorithm, variant, version, settings, trials)

    def stored_trials(self, keys: Sequence[tuple[str, str]]) -> list:
        """(name, file hash) pairs as trial references with the groups recorded for them."""
        db = self._conn()
        known = {(n, h): json.loads(g) for n, h, g in db.execute("SELECT name, file_hash, groups FROM trials")}
        return [_StoredTrial(n, h, tuple(known.get((n, h), ()))) for n, h in keys]

    def groups(self) -> list[Group]:
        rows = self._conn().execute("SELECT name, level, category FROM groups ORDER BY position").fetchall()
        return [Group(n, int(lv), c) for n, lv, c in rows]

    def n_trials_total(self) -> int:
        row = self._conn().execute("SELECT value FROM meta WHERE key = 'n_trials_total'").fetchone()
        return int(row[0]) if row else N_TRIALS_TOTAL

    def entries(self) -> list[StoreEntry]:
        rows = (
            self._conn()
            .execute(
                "SELECT algorithm, variant, version, COUNT(DISTINCT params), COUNT(DISTINCT trial), COUNT(*), "
                f"SUM(status != 'ok') FROM results WHERE {_CLEAN} "
                "GROUP BY algorithm, variant, version ORDER BY algorithm, variant, version"
            )
            .fetchall()
        )
        out = []
        for a, v, ver, n_s, n_t, n_r, n_f in rows:
            info = self.algorithm_info(a, ver)
            out.append(
                StoreEntry(
                    a, v, ver, n_s, n_t, n_r, int(n_f or 0), info.label(v), info.kind, info.dims_of(v), info.recorded
                )
            )
        return out

    def rows(self, algorithm: str | None = None, variant: str | None = None) -> list[dict]:
        """The flat results table, optionally for one algorithm (and variant)."""
        sql, args = "", []
        if algorithm:
            sql, args = "WHERE algorithm = ?", [algorithm]
            if variant:
                sql, args = sql + " AND variant = ?", [*args, variant]
        return self._flat_rows(sql + " ORDER BY algorithm, variant, version, params, trial", args)

    def perturbed_rows(self) -> list[dict]:
        """The flat results table's rows of perturbed trials (robustness sweeps), which :meth:`load`
        and :meth:`entries` leave out."""
        return self._flat_rows(f"WHERE NOT {_CLEAN}")

    def export_csv(self, path: str | os.PathLike, algorithm: str | None = None, variant: str | None = None) -> int:
        rows = self.rows(algorithm, variant)

        def write(tmp: Path) -> None:
            with open(tmp, "w", newline="", encoding="utf-8") as f:
                w = csv.DictWriter(f, fieldnames=COLUMNS)
                w.writeheader()
                w.writerows(rows)

        atomic_write(path, write)
        return len(rows)

    def export_parquet(self, path: str | os.PathLike, algorithm: str | None = None, variant: str | None = None) -> int:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise SelectionError("Parquet export needs pyarrow", hint="pip install pyarrow, or use --csv") from None
        rows = self.rows(algorithm, variant)
        types = {c: pa.float64() for c in COLUMNS if c.endswith(("_deg", "_s", "_at"))}
        schema = pa.schema([(c, types.get(c, pa.string())) for c in COLUMNS])
        atomic_write(path, lambda tmp: pq.write_table(pa.Table.from_pylist(rows, schema=schema), tmp))
        return len(rows)

    # -- helpers ----------------------------------------------------------------------------------
    def _has_table(self, name: str) -> bool:
        # A schema-1 store opened only for reading has not gained the tables of schema 2.
        query = "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?"
        return self._conn().execute(query, (name,)).fetchone() is not None

    def _select(
        self, algorithm: str, variant: str, version: str, trial_names: list[str], params: list[str] | None
    ) -> list[tuple]:
        # Only the columns lookup uses, runtime next to the RMSE: fewer objects per row of a big grid.
        sql = (
            "SELECT params, trial, file_hash, total_rmse_deg, heading_rmse_deg, inclination_rmse_deg, runtime_s, "
            f"status, reason, created_at, {'checksum' if self._verified else 'NULL'} FROM results "
            f"WHERE algorithm=? AND variant=? AND version=? AND trial IN ({','.join('?' * len(trial_names))})"
        )
        args = [algorithm, variant, version, *trial_names]
        if params is not None:
            sql += f" AND params IN ({','.join('?' * len(params))})"
            args += params
        return self._fetch(sql, args)

    def _fetch(self, sql: str, args: Sequence = ()) -> list[tuple]:
        db = self._conn()  # opened first: its own errors keep their own messages
        try:
            return db.execute(sql, args).fetchall()
        except sqlite3.OperationalError as e:
            if "decode" not in str(e):  # a flipped byte in a text column: no longer UTF-8
                raise
            raise _damaged(str(self.path), f"unreadable text in a result row: {e}") from None

    def _flat_rows(self, where: str = "", args: Sequence = ()) -> list[dict]:
        """Rows of the flat results table (all columns), each verified against its checksum."""
        checksum = "checksum" if self._verified else "NULL"
        rows = self._fetch(f"SELECT {', '.join(COLUMNS)}, {checksum} FROM results {where}", args)
        if self._verified and rows:
            c = list(zip(*rows, strict=True))
            _check_rows(str(self.path), c[: len(COLUMNS)], c[len(COLUMNS)], [(r[3], r[4]) for r in rows])
        return [dict(zip(COLUMNS, r[: len(COLUMNS)], strict=True)) for r in rows]

    def _resolve(self, algorithm: str, variant: str | None, version: str | None) -> tuple[str, str]:
        db = self._conn()
        stored = db.execute(
            "SELECT variant, version, MAX(created_at) FROM results WHERE algorithm=? "
            "GROUP BY variant, version ORDER BY MAX(created_at)",
            (algorithm,),
        ).fetchall()
        if not stored:
            known = sorted({e.algorithm for e in self.entries()})
            raise SelectionError(
                f"no stored results for algorithm '{algorithm}' in {self.path}",
                hint=("stored: " + ", ".join(known)) if known else "run `broadbench search` first",
            )
        # Only the installed version is asked of the registry: stored numbers of an older version must
        # never pass for the current algorithm's. Everything else comes from the stored metadata.
        registered = _registered(algorithm)
        variants = sorted({v for v, _, _ in stored})
        if variant is None:
            newest = stored[-1][1] if registered is None else registered.version
            default = self.algorithm_info(algorithm, newest).default_variant
            if default in variants:
                variant = default
            elif len(variants) == 1:
                variant = variants[0]
            else:
                raise SelectionError(
                    f"algorithm '{algorithm}' has results for several variants",
                    hint="choose one with --variant: " + ", ".join(variants),
                )
        versions = [ver for v, ver, _ in stored if v == variant]
        if not versions:
            raise SelectionError(
                f"no stored results for {algorithm} variant '{variant}'", hint="stored variants: " + ", ".join(variants)
            )
        if version is None:
            if registered is not None and registered.version not in versions:
                # Only older versions are stored: never pass their numbers off as the current algorithm's.
                raise SelectionError(
                    f"no stored results for {algorithm}:{variant} version '{registered.version}' (the installed one)",
                    hint="run `broadbench search` again, or choose a stored "
                    "version with --version: " + ", ".join(versions),
                )
            version = registered.version if registered is not None else versions[-1]
        elif version not in versions:
            raise SelectionError(
                f"no stored results for {algorithm}:{variant} version '{version}'",
                hint="stored versions: " + ", ".join(versions),
            )
        return variant, version


# -- row checksums -----------------------------------------------------------------------------------
# SQLite's page check (quick_check on open) finds broken pages and b-trees, not a flipped byte inside a
# stored value: every result row carries a checksum of all its columns, verified whenever rows are read.
_TEXT = frozenset(c for c in COLUMNS if not c.endswith(("_deg", "_s", "_at")))
_NULL_TEXT = np.uint64(1 << 32)  # outside crc32's range: a NULL where text belongs cannot pass for text
_MIX = np.uint64(0x9E3779B97F4A7C15)


def _text_sums(values) -> np.ndarray:
    # A grid repeats each key and trial ~10^3 times: one crc32 per distinct text.
    if isinstance(values, str) or values is None:
        values = [values]
    cache: dict = {}
    sums = [
        cache[v] if v in cache else cache.setdefault(v, _NULL_TEXT if v is None else zlib.crc32(v.encode()))
        for v in values
    ]
    return np.array(sums, dtype=np.uint64)


def _float_bits(values) -> np.ndarray:
    # NULL reads back as NaN and SQLite may keep an integral REAL as an integer (-0.0 as 0): one bit pattern each.
    x = np.atleast_1d(np.asarray(values, dtype=float))
    return (np.where(np.isnan(x), np.nan, x) + 0.0).view(np.uint64)


def _row_checksums(columns: Sequence) -> np.ndarray:
    """One 64-bit checksum per row from its columns in :data:`COLUMNS` order: each a per-row sequence,
    one value for every row, or for text the :func:`_text_sums` of the column. Each column is folded in
    by a bijection of the running value, so a row that differs in any one column (crc32 of text, IEEE
    bits of numbers) always gets another checksum."""
    h = np.uint64(0x2545F4914F6CDD1D)
    for name, column in zip(COLUMNS, columns, strict=True):
        if name not in _TEXT:
            part = _float_bits(column)
        elif isinstance(column, np.ndarray) and column.dtype == np.uint64:
            part = column  # already _text_sums of the column
        else:
            part = _text_sums(column)
        h = (h ^ part) * _MIX
        h ^= h >> np.uint64(29)
    return np.atleast_1d(h).view(np.int64)


def _check_rows(where: str, columns: Sequence, stored: Sequence, keys: Sequence[tuple[str, str]]) -> None:
    """Raises the one-line damaged-store error naming the first row whose checksum does not match
    (``keys``: each row's parameter key and trial name, as read)."""
    valid = [isinstance(c, int) for c in stored]  # a damaged checksum may read back as NULL, REAL or text
    got = np.array([c if ok else 0 for c, ok in zip(stored, valid, strict=True)], dtype=np.int64)
    bad = np.flatnonzero((_row_checksums(columns) != got) | ~np.array(valid, dtype=bool))
    if bad.size:
        k = int(bad[0])
        algorithm, variant = (c[k] if isinstance(c, list | tuple) else c for c in columns[:2])
        params, trial = keys[k]
        raise _damaged(
            where, f"{bad.size} result row(s) fail their checksum, first {algorithm}:{variant} {params} on {trial}"
        )


def _schema_version(db: sqlite3.Connection) -> str | None:
    row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    return row[0] if row else None


def _create_schema(db: sqlite3.Connection) -> None:
    # executescript would commit on its own; statement by statement stays inside the open's transaction.
    for statement in filter(str.strip, _SCHEMA.split(";")):
        db.execute(statement)


def _migrate(db: sqlite3.Connection) -> None:
    """An older store (schema 1 to 3) made this version's, inside the open's transaction: rows without
    checksums get theirs, this version's tables are created (schema 1 lacked some), every row moves to
    the id-keyed ``cells`` (its checksum covers the same columns, read through the ``results`` view) and
    the old tables go."""
    if not _has_checksums(db):
        _add_checksums(db)
    db.execute("ALTER TABLE results RENAME TO results_3")
    db.execute("ALTER TABLE trials RENAME TO trials_3")
    _create_schema(db)
    db.execute("INSERT INTO trials (name, file_hash, groups, path) SELECT name, file_hash, groups, path FROM trials_3")
    db.execute("INSERT OR IGNORE INTO trials (name, file_hash) SELECT DISTINCT trial, file_hash FROM results_3")
    db.execute(
        "INSERT INTO settings (algorithm, variant, version, params) "
        "SELECT DISTINCT algorithm, variant, version, params FROM results_3"
    )
    db.execute(
        "INSERT INTO cells SELECT s.id, t.id, r.total_rmse_deg, r.heading_rmse_deg, r.inclination_rmse_deg, "
        "r.runtime_s, r.status, r.reason, r.created_at, r.checksum FROM results_3 r "
        "JOIN settings s USING (algorithm, variant, version, params) "
        "JOIN trials t ON t.name = r.trial AND t.file_hash = r.file_hash"
    )
    db.execute("DROP TABLE results_3")
    db.execute("DROP TABLE trials_3")


_ID_KEYS = {"settings": ("algorithm", "variant", "version", "params"), "trials": ("name", "file_hash")}
"""The unique key of each id table (a trial row added here has no groups yet: :meth:`record_dataset` adds them)."""


def _ids(db: sqlite3.Connection, table: str, keys: Sequence[tuple[str, ...]]) -> list[int]:
    """The id of each key of ``table`` (``settings`` or ``trials``), added if new."""
    names = _ID_KEYS[table]
    db.executemany(f"INSERT OR IGNORE INTO {table} ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})", keys)
    find = f"SELECT id FROM {table} WHERE {' AND '.join(f'{n} = ?' for n in names)}"
    return [db.execute(find, k).fetchone()[0] for k in keys]


def _has_checksums(db: sqlite3.Connection) -> bool:
    return any(r[1] == "checksum" for r in db.execute("PRAGMA table_info(results)"))


def _add_checksums(db: sqlite3.Connection) -> None:
    """Schema 2 to 3, inside the open's transaction: the column, and the checksum of every row kept."""
    db.execute("ALTER TABLE results ADD COLUMN checksum INTEGER")
    rows = db.execute(f"SELECT {', '.join(COLUMNS)} FROM results").fetchall()
    if rows:
        sums = _row_checksums(list(zip(*rows, strict=True))).tolist()
        db.executemany(
            "UPDATE results SET checksum = ? WHERE algorithm=? AND variant=? AND version=? AND params=? AND trial=? "
            "AND file_hash=?",
            [(c, *r[:6]) for c, r in zip(sums, rows, strict=True)],
        )


def _damaged(where: str, detail: str) -> DataError:
    return DataError(
        f"results store is damaged ({detail})",
        where=where,
        hint="nothing was read from it or written to it; restore a backup or give another --store PATH",
    )


@dataclass(frozen=True)
class _StoredTrial:
    """What the store knows about a trial: enough to key and group its rows."""

    name: str
    file_hash: str
    groups: tuple[str, ...]


class _QuickCheckFailed(Exception):
    """quick_check found a problem."""


class _transaction:
    """BEGIN IMMEDIATE ... COMMIT: takes the write lock up front so concurrent writers queue, not fail."""

    def __init__(self, db: sqlite3.Connection):
        self.db = db

    def __enter__(self):
        self.db.execute("BEGIN IMMEDIATE")

    def __exit__(self, exc_type, exc, tb):
        self.db.execute("COMMIT" if exc_type is None else "ROLLBACK")
        return False


def _registered(algorithm: str):
    from broadbench.algorithms import get

    try:
        return get(algorithm, load=False)
    except SelectionError:  # results of a plugin that is not installed here still load
        return None


def _stored_run(row) -> StoredRun:
    run_id, algorithm, variant, version, mode, settings, trials, created_at = row
    return StoredRun(
        run_id,
        algorithm,
        variant,
        version,
        mode,
        [json.loads(k) for k in json.loads(settings)],
        [tuple(t) for t in json.loads(trials)],
        created_at,
    )
