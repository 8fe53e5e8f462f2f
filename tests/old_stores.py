"""Results stores as older broadbench versions wrote them, for the migration tests: a store written by
this version, rewritten into the layout of schema 3 (one row per cell, keyed by its text columns). The
DDL below is schema 3's, frozen here: the package no longer holds it."""

from __future__ import annotations

import sqlite3
from pathlib import Path

SCHEMA_3 = """
CREATE TABLE results_3 (
    algorithm TEXT NOT NULL, variant TEXT NOT NULL, version TEXT NOT NULL, params TEXT NOT NULL,
    trial TEXT NOT NULL, file_hash TEXT NOT NULL,
    total_rmse_deg REAL, heading_rmse_deg REAL, inclination_rmse_deg REAL,
    status TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '', runtime_s REAL, created_at REAL NOT NULL,
    checksum INTEGER,
    PRIMARY KEY (algorithm, variant, version, params, trial, file_hash)
) WITHOUT ROWID;
INSERT INTO results_3 SELECT algorithm, variant, version, params, trial, file_hash, total_rmse_deg,
    heading_rmse_deg, inclination_rmse_deg, status, reason, runtime_s, created_at, checksum FROM results;
CREATE TABLE trials_3 (
    name TEXT NOT NULL, file_hash TEXT NOT NULL, groups TEXT NOT NULL, path TEXT NOT NULL,
    PRIMARY KEY (name, file_hash)
) WITHOUT ROWID;
INSERT INTO trials_3 SELECT name, file_hash, groups, path FROM trials;
DROP VIEW results;
DROP TABLE cells;
DROP TABLE settings;
DROP TABLE trials;
ALTER TABLE results_3 RENAME TO results;
ALTER TABLE trials_3 RENAME TO trials;
UPDATE meta SET value = '3' WHERE key = 'schema_version';
"""


def as_schema_3(path: Path) -> None:
    """Rewrites the (closed) store at ``path`` as schema 3 laid it out, every row and checksum kept,
    folded into its main file."""
    with sqlite3.connect(path) as db:
        db.executescript(SCHEMA_3)
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
