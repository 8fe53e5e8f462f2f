"""A BROAD dataset folder: ``trials.json`` plus trial files, flat or in ``data_hdf5/`` / ``data_mat/``."""

from __future__ import annotations

import fnmatch
import json
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from broadbench import N_TRIALS_TOTAL
from broadbench.data.location import resolve_data_dir
from broadbench.data.trial import Trial, load_trial
from broadbench.errors import DataError, SelectionError

LOAD_THREADS = 2
"""Threads that load a selection's files (h5py serialises its reads, so few are enough)."""

FORMAT_DIRS = {"hdf5": "data_hdf5", "mat": "data_mat"}
SUFFIXES = {"hdf5": (".hdf5", ".h5"), "mat": (".mat",)}
_FETCH_HINT = "run `broadbench data fetch`, or point --data / BROADBENCH_DATA at a BROAD folder"


@dataclass(frozen=True)
class Group:
    name: str
    level: int = 0
    category: str = ""


@dataclass(frozen=True)
class TrialEntry:
    """A trial listed in trials.json and the files that hold it here (empty when missing)."""

    name: str
    description: str
    groups: tuple[str, ...]
    files: dict[str, Path] = field(default_factory=dict, hash=False, compare=False)

    @property
    def present(self) -> bool:
        return bool(self.files)

    @property
    def number(self) -> int | None:
        head = self.name.split("_", 1)[0]
        return int(head) if head.isdigit() else None

    def path(self) -> Path:
        """Preferred file: HDF5 where present, else MAT."""
        for fmt in FORMAT_DIRS:
            if fmt in self.files:
                return self.files[fmt]
        raise DataError(f"trial {self.name} is not present", hint=_FETCH_HINT)


class Dataset:
    """Trials of one folder; a trial present in several formats counts once."""

    def __init__(self, root: Path, groups: list[Group], entries: list[TrialEntry]):
        self.root, self.groups, self.entries = root, groups, entries
        self._cache: dict[str, Trial] = {}

    @classmethod
    def open(cls, root: str | Path | None = None) -> Dataset:
        root = resolve_data_dir(root)
        if not root.is_dir():
            raise DataError("dataset folder not found", where=str(root), hint=_FETCH_HINT)
        index = _find_index(root)
        try:
            meta = json.loads(index.read_text(encoding="utf-8"))
            raw_trials = meta["trials"]
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise DataError(f"not a BROAD trials.json ({e})", where=str(index), hint=_FETCH_HINT) from None
        groups = [Group(g["name"], int(g.get("level", 0)), g.get("category", "")) for g in meta.get("groups", [])]
        known = {g.name for g in groups}
        entries = []
        for name, info in raw_trials.items():
            trial_groups = tuple(info.get("groups", []))
            groups += [Group(g) for g in trial_groups if g not in known]
            known.update(trial_groups)
            entries.append(TrialEntry(name, info.get("description", ""), trial_groups, _find_files(root, name)))
        return cls(root, groups, entries)

    @property
    def n_total(self) -> int:
        return max(len(self.entries), N_TRIALS_TOTAL)

    @property
    def present(self) -> list[TrialEntry]:
        return [e for e in self.entries if e.present]

    def entry(self, name: str) -> TrialEntry:
        for e in self.select(name):
            return e
        raise SelectionError(f"unknown trial '{name}'")  # pragma: no cover - select raises first

    def select(self, spec: str | None = None, *, present_only: bool = False) -> list[TrialEntry]:
        """Trials matching a comma-separated selection, in dataset order.

        Tokens: ``all``, a full name, a number (``2``, ``02``), a range (``24-31``), a glob
        (``*magnet*``) or a group (``group:disturbed``).
        """
        chosen: set[str] = set()
        for token in (spec or "all").split(","):
            token = token.strip()
            if not token:
                continue
            hits = self._match(token)
            if not hits:
                raise SelectionError(
                    f"no trial matches '{token}'",
                    hint="use a name, number, range like 24-31, a glob, or group:NAME (see `broadbench data list`)",
                )
            chosen.update(hits)
        result = [e for e in self.entries if e.name in chosen and (e.present or not present_only)]
        if present_only and not result:
            raise SelectionError(f"none of the trials selected by '{spec}' is present in {self.root}", hint=_FETCH_HINT)
        return result

    def _match(self, token: str) -> set[str]:
        if token == "all":
            return {e.name for e in self.entries}
        if token.startswith("group:"):
            group = token[len("group:") :]
            if group not in {g.name for g in self.groups}:
                raise SelectionError(
                    f"unknown group '{group}'", hint="known groups: " + ", ".join(g.name for g in self.groups)
                )
            return {e.name for e in self.entries if group in e.groups}
        if m := re.fullmatch(r"(\d+)-(\d+)", token):
            lo, hi = int(m[1]), int(m[2])
            return {e.name for e in self.entries if e.number is not None and lo <= e.number <= hi}
        if token.isdigit():
            return {e.name for e in self.entries if e.number == int(token)}
        if any(c in token for c in "*?["):
            return {e.name for e in self.entries if fnmatch.fnmatchcase(e.name, token)}
        return {e.name for e in self.entries if e.name == token}

    def load(self, entry: TrialEntry | str) -> Trial:
        if isinstance(entry, str):
            entry = self.entry(entry)
        if entry.name not in self._cache:
            self._cache[entry.name] = load_trial(
                entry.path(), name=entry.name, description=entry.description, groups=entry.groups
            )
        return self._cache[entry.name]

    def trials(self, spec: str | None = None) -> list[Trial]:
        """Loaded trials of a selection, present ones only."""
        entries = self.select(spec, present_only=True)
        if len(entries) <= 1:
            return [self.load(e) for e in entries]
        # HDF5/zlib decompression, hashing and NumPy checks release the GIL in part, so a second
        # thread overlaps one file's decompression with another's checks. map keeps the order, and
        # the first bad file (in dataset order) raises, as in a serial loop.
        with ThreadPoolExecutor(LOAD_THREADS) as pool:
            return list(pool.map(self.load, entries))


def _find_index(root: Path) -> Path:
    for candidate in [root / "trials.json"] + [root / d / "trials.json" for d in FORMAT_DIRS.values()]:
        if candidate.is_file():
            return candidate
    raise DataError("no trials.json in the dataset folder", where=str(root), hint=_FETCH_HINT)


def _find_files(root: Path, name: str) -> dict[str, Path]:
    found = {}
    for fmt, sub in FORMAT_DIRS.items():
        for folder in (root / sub, root):
            for suffix in SUFFIXES[fmt]:
                p = folder / f"{name}{suffix}"
                if p.is_file() and fmt not in found:
                    found[fmt] = p
    return found
