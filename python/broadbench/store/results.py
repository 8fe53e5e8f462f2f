"""SQLite implementation of the results store (see :mod:`broadbench.store`)."""

from __future__ import annotations

import csv
import json
import os
import sqlite3
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from broadbench import N_TRIALS_TOTAL
from broadbench.data.dataset import Group
from broadbench.errors import DataError, SelectionError
from broadbench.results import MISSING, OK, GridResult

DEFAULT_STORE = "broadbench-results.sqlite"
SCHEMA_VERSION = "1"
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
CREATE TABLE IF NOT EXISTS results (
    algorithm TEXT NOT NULL, variant TEXT NOT NULL, version TEXT NOT NULL, params TEXT NOT NULL,
    trial TEXT NOT NULL, file_hash TEXT NOT NULL,
    total_rmse_deg REAL, heading_rmse_deg REAL, inclination_rmse_deg REAL,
    status TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '', runtime_s REAL, created_at REAL NOT NULL,
    PRIMARY KEY (algorithm, variant, version, params, trial, file_hash)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS trials (
    name TEXT NOT NULL, file_hash TEXT NOT NULL, groups TEXT NOT NULL, path TEXT NOT NULL,
    PRIMARY KEY (name, file_hash)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS groups (
    name TEXT PRIMARY KEY, level INTEGER NOT NULL, category TEXT NOT NULL, position INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""


_CLEAN = "instr(trial, '~') = 0"
"""Rows of clean trials: a perturbed trial's name carries ``~`` (:data:`broadbench.perturb.SEP`); its
rows are robustness results (:mod:`broadbench.robustness`), never part of an algorithm's clean grid."""


def canonical_params(values: dict[str, float]) -> str:
    """The store key of a setting: sorted names, floats in their shortest round-trip form."""
    return json.dumps({k: float(values[k]) for k in sorted(values)}, sort_keys=True, separators=(",", ":"))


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

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _num(v: float) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


class ResultsStore:
    """A results database file; opened on first use, one connection per process."""

    def __init__(self, path: str | os.PathLike = DEFAULT_STORE):
        self.path = Path(path)
        self._db: sqlite3.Connection | None = None
        self._pid: int | None = None

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.path)!r})"

    # -- connection -----------------------------------------------------------------------------
    def _conn(self) -> sqlite3.Connection:
        if self._db is None or self._pid != os.getpid():  # a forked child must not share the parent's handle
            if not self.path.parent.exists():
                raise DataError(
                    "folder of the results store does not exist",
                    where=str(self.path),
                    hint="create it or give another --store PATH",
                )
            try:
                db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
                db.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
                db.execute("PRAGMA journal_mode = WAL")
                # NORMAL in WAL mode: a committed transaction survives a killed process (not a power cut).
                db.execute("PRAGMA synchronous = NORMAL")
                with _transaction(db):
                    # executescript would commit on its own; statement by statement stays inside the lock.
                    for statement in filter(str.strip, _SCHEMA.split(";")):
                        db.execute(statement)
                    db.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (SCHEMA_VERSION,))
                version = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0]
            except sqlite3.DatabaseError as e:
                raise DataError(
                    f"not a broadbench results store ({e})",
                    where=str(self.path),
                    hint="give another --store PATH or delete the file",
                ) from None
            if version != SCHEMA_VERSION:
                raise DataError(
                    f"results store has schema version {version}, this broadbench writes {SCHEMA_VERSION}",
                    where=str(self.path),
                    hint="use a new --store PATH",
                )
            self._db, self._pid = db, os.getpid()
        return self._db

    def close(self) -> None:
        if self._db is not None and self._pid == os.getpid():
            self._db.close()
        self._db = None

    # -- writing ----------------------------------------------------------------------------------
    def put(self, cells: Iterable[Cell]) -> int:
        """Writes cells in one transaction (all or nothing); returns how many."""
        now = time.time()
        rows = [
            (
                c.algorithm,
                c.variant,
                c.version,
                canonical_params(c.params),
                c.trial,
                c.file_hash,
                *map(_num, c.rmse_deg),
                c.status,
                c.reason,
                _num(c.runtime_s),
                now,
            )
            for c in cells
        ]
        if rows:
            db = self._conn()
            with _transaction(db):
                db.executemany(f"INSERT OR REPLACE INTO results VALUES ({','.join('?' * len(COLUMNS))})", rows)
        return len(rows)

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
        n = len(settings) * len(trials)
        values = np.column_stack(
            [np.asarray(rmse_deg, dtype=float).reshape(n, 3), np.asarray(runtime_s, dtype=float).reshape(n)]
        ).astype(object)
        values[~np.isfinite(values.astype(float))] = None
        keys = [canonical_params(s) for s in settings]
        now = time.time()
        pairs = ((k, t) for k in keys for t in trials)
        rows = [
            (algorithm, variant, version, k, t[0], t[1], v[0], v[1], v[2], st, rs, v[3], now)
            for (k, t), v, st, rs in zip(pairs, values.tolist(), status, reason, strict=True)
        ]
        if rows:
            db = self._conn()
            with _transaction(db):
                db.executemany(f"INSERT OR REPLACE INTO results VALUES ({','.join('?' * len(COLUMNS))})", rows)
        return len(rows)

    def record_dataset(
        self, trials: Sequence, groups: Sequence[Group] = (), n_trials_total: int = N_TRIALS_TOTAL
    ) -> None:
        """Remembers trial groups, the dataset's group list and size, so loading needs no dataset."""
        db = self._conn()
        with _transaction(db):
            db.executemany(
                "INSERT OR REPLACE INTO trials VALUES (?, ?, ?, ?)",
                [(t.name, t.file_hash, json.dumps(list(t.groups)), str(t.path or "")) for t in trials],
            )
            if groups:
                db.executemany(
                    "INSERT OR REPLACE INTO groups VALUES (?, ?, ?, ?)",
                    [(g.name, g.level, g.category, i) for i, g in enumerate(groups)],
                )
            db.execute("INSERT OR REPLACE INTO meta VALUES ('n_trials_total', ?)", (str(n_trials_total),))

    # -- reading ----------------------------------------------------------------------------------
    def lookup(
        self, algorithm: str, variant: str, version: str, settings: list[dict[str, float]], trials: Sequence
    ) -> GridResult:
        """The stored cells of exactly these settings x trials (keyed by each trial's file hash);
        absent cells have status ``missing``."""
        index = {canonical_params(s): i for i, s in enumerate(settings)}
        columns = {(t.name, t.file_hash): j for j, t in enumerate(trials)}
        rmse = np.full((len(settings), len(trials), 3), np.nan)
        status = np.full((len(settings), len(trials)), MISSING, dtype=object)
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
            rmse[ii, jj], runtime[ii, jj] = values[:, :3], values[:, 3]
            status[ii, jj] = np.array([h[2][7] for h in hits], dtype=object)
            reasons.update(((i, j), row[8]) for i, j, row in hits if row[7] != OK)
        for i, j in zip(*np.nonzero(status == MISSING), strict=True):
            reasons[(int(i), int(j))] = "not evaluated yet"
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

    def load(self, algorithm: str, variant: str | None = None, *, version: str | None = None) -> GridResult:
        """Everything stored for one algorithm variant: all its settings x all its trials.

        The version defaults to the registered algorithm's current one (else the newest stored);
        a trial stored with several file hashes counts with its newest.
        """
        variant, version = self._resolve(algorithm, variant, version)
        db = self._conn()
        newest = db.execute(
            "SELECT trial, file_hash FROM results WHERE algorithm=? AND variant=? AND version=? "
            f"AND {_CLEAN} GROUP BY trial, file_hash ORDER BY MAX(created_at)",
            (algorithm, variant, version),
        ).fetchall()
        hashes = dict(newest)  # later (newer) rows overwrite older hashes of the same trial
        known = {(n, h): json.loads(g) for n, h, g in db.execute("SELECT name, file_hash, groups FROM trials")}
        trials = [_StoredTrial(n, h, tuple(known.get((n, h), ()))) for n, h in sorted(hashes.items())]
        rows = db.execute(
            f"SELECT DISTINCT params FROM results WHERE algorithm=? AND variant=? AND version=? AND {_CLEAN}",
            (algorithm, variant, version),
        ).fetchall()
        settings = sorted((_ordered(algorithm, json.loads(p)) for (p,) in rows), key=lambda s: tuple(s.values()))
        return self.lookup(algorithm, variant, version, settings, trials)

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
        return [StoreEntry(a, v, ver, n_s, n_t, n_r, int(n_f or 0)) for a, v, ver, n_s, n_t, n_r, n_f in rows]

    def rows(self, algorithm: str | None = None, variant: str | None = None) -> list[dict]:
        """The flat results table, optionally for one algorithm (and variant)."""
        sql, args = "SELECT * FROM results", []
        if algorithm:
            sql, args = sql + " WHERE algorithm = ?", [algorithm]
            if variant:
                sql, args = sql + " AND variant = ?", [*args, variant]
        rows = self._conn().execute(sql + " ORDER BY algorithm, variant, version, params, trial", args).fetchall()
        return [dict(zip(COLUMNS, r, strict=True)) for r in rows]

    def perturbed_rows(self) -> list[dict]:
        """The flat results table's rows of perturbed trials (robustness sweeps), which :meth:`load`
        and :meth:`entries` leave out."""
        rows = self._conn().execute(f"SELECT * FROM results WHERE NOT {_CLEAN}").fetchall()
        return [dict(zip(COLUMNS, r, strict=True)) for r in rows]

    def export_csv(self, path: str | os.PathLike, algorithm: str | None = None, variant: str | None = None) -> int:
        rows = self.rows(algorithm, variant)
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(rows)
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
        pq.write_table(pa.Table.from_pylist(rows, schema=schema), path)
        return len(rows)

    # -- helpers ----------------------------------------------------------------------------------
    def _select(self, algorithm: str, variant: str, version: str, trial_names: list[str], params: list[str] | None):
        # Only the columns lookup uses, runtime next to the RMSE: fewer objects per row of a big grid.
        sql = (
            "SELECT params, trial, file_hash, total_rmse_deg, heading_rmse_deg, inclination_rmse_deg, runtime_s, "
            "status, reason FROM results WHERE algorithm=? AND variant=? AND version=? "
            f"AND trial IN ({','.join('?' * len(trial_names))})"
        )
        args = [algorithm, variant, version, *trial_names]
        if params is not None:
            sql += f" AND params IN ({','.join('?' * len(params))})"
            args += params
        return self._conn().execute(sql, args)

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
        registered = _registered(algorithm)
        variants = sorted({v for v, _, _ in stored})
        if variant is None:
            if registered is not None and registered.default_variant in variants:
                variant = registered.default_variant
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


@dataclass(frozen=True)
class _StoredTrial:
    """What the store knows about a trial: enough to key and group its rows."""

    name: str
    file_hash: str
    groups: tuple[str, ...]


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


def _ordered(algorithm: str, setting: dict[str, float]) -> dict[str, float]:
    """Parameter names in the algorithm's declared order when it is registered."""
    algo = _registered(algorithm)
    if algo is None:
        return setting
    names = [p.name for p in algo.params if p.name in setting]
    return {k: setting[k] for k in names + sorted(set(setting) - set(names))}
