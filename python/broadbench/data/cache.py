"""A cache of decoded, validated trials, so that a run does not decompress every HDF5/MAT file again.

Entries are uncompressed ``.npz`` files in the user cache directory (``$BROADBENCH_CACHE`` overrides it,
``off`` disables caching), keyed by the trial file's absolute path, size, modification time, inode and
status-change time, plus a digest of samples of its content (:func:`fingerprint`). Replacing a file —
even with other bytes of the same size and a restored modification time — makes its entry unreachable:
every write and every ``utime`` sets the status-change time, a rename brings another inode, and the
content samples catch what a file system without those would miss. Each entry stores the file's
SHA-256 taken when it was decoded, which is what the results store keys on. Writing is atomic and best
effort: a cache that cannot be written just means the next run decodes again.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import platformdirs

from broadbench.readers import NPY_LOCK

ENV_VAR = "BROADBENCH_CACHE"
_FORMAT = "1"  # bump when the layout of an entry changes


def cache_dir() -> Path | None:
    value = os.environ.get(ENV_VAR)
    if value == "off":
        return None
    return Path(value) if value else Path(platformdirs.user_cache_dir("broadbench")) / "trials"


SAMPLE_BYTES = 4096
N_SAMPLES = 64
"""Blocks read for the fingerprint: the first, the last and 62 spread evenly between them (256 KiB at most)."""


def fingerprint(path: Path) -> str:
    """A cheap identity of a file's current content: its stat identity (size, mtime, inode, ctime)
    and a BLAKE2 digest of :data:`N_SAMPLES` blocks spread over it. Measured on a loaded 2-core machine,
    files in the page cache: 1.6 ms per BROAD trial file (50 ms for all 30 present trials), where a
    SHA-256 of the whole file takes ~20 ms (0.43 s for the 83 MB of HDF5 files)."""
    st = path.stat()
    h = hashlib.blake2b(f"{st.st_size}|{st.st_mtime_ns}|{st.st_ino}|{st.st_ctime_ns}".encode(), digest_size=20)
    with open(path, "rb") as f:
        last = max(st.st_size - SAMPLE_BYTES, 0)
        for offset in sorted({last * k // (N_SAMPLES - 1) for k in range(N_SAMPLES)}):
            h.update(os.pread(f.fileno(), SAMPLE_BYTES, offset))
    return h.hexdigest()


def _entry(path: Path) -> Path | None:
    root = cache_dir()
    if root is None:
        return None
    key = hashlib.sha1(f"{_FORMAT}|{path.resolve()}|{fingerprint(path)}".encode()).hexdigest()
    return root / f"{key}.npz"


def load(path: Path) -> tuple[dict[str, np.ndarray], float, str, str] | None:
    """(arrays, rate, info, file_sha256) of a cached decode of ``path``, or None."""
    entry = _entry(path)
    if entry is None or not entry.is_file():
        return None
    try:
        with NPY_LOCK, np.load(entry, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files if not k.startswith("_")}
            return arrays, float(f["_rate"]), str(f["_info"]), str(f["_sha256"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        return None  # a damaged entry is decoded again and overwritten


def store(path: Path, arrays: dict[str, np.ndarray], rate: float, info: str, sha256: str) -> None:
    entry = _entry(path)
    if entry is None:
        return
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=entry.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as out:
            # numpy's stub lets a **dict fill the bool allow_pickle; these keys are array names only.
            np.savez(out, **arrays, _rate=rate, _info=info, _sha256=sha256)  # type: ignore[arg-type]
        os.replace(tmp, entry)
    except OSError:
        pass
