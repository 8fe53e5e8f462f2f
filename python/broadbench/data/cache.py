"""A cache of decoded, validated trials, so that a run does not decompress every HDF5/MAT file again.

Entries are files of raw arrays behind a JSON header in the user cache directory (``$BROADBENCH_CACHE``
overrides it, ``off`` disables caching), mapped into memory when read: a trial's arrays are read-only views
of the page cache, so loading every trial costs a header each and the samples are read only where a run
touches them (a search whose cells are all stored reads little more than the motion masks). Entries
are keyed by the trial file's absolute path, size, modification time, inode and status-change time, plus
a digest of samples of its content (:func:`fingerprint`). Replacing a file —
even with other bytes of the same size and a restored modification time — makes its entry unreachable:
every write and every ``utime`` sets the status-change time, a rename brings another inode, and the
content samples catch what a file system without those would miss. Each entry stores the file's
SHA-256 taken when it was decoded, which is what the results store keys on. Writing is atomic and best
effort: a cache that cannot be written just means the next run decodes again.
"""

from __future__ import annotations

import hashlib
import json
import math
import mmap
import os
import tempfile
from pathlib import Path

import numpy as np
import platformdirs

ENV_VAR = "BROADBENCH_CACHE"
_FORMAT = "2"  # bump when the layout of an entry changes
_MAGIC = b"BBTRIAL2"
_ALIGN = 64  # each array starts on a cache line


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
    return root / f"{key}.trial"


def _data_start(header_bytes: int) -> int:
    return -(-(len(_MAGIC) + 8 + header_bytes) // _ALIGN) * _ALIGN


def load(path: Path) -> tuple[dict[str, np.ndarray], float, str, str] | None:
    """(arrays, rate, info, file_sha256) of a cached decode of ``path``, or None. The arrays are read-only
    views of the mapped entry; an entry is only ever replaced whole (a new file), never rewritten, so a
    mapping stays valid for as long as its arrays live."""
    entry = _entry(path)
    if entry is None or not entry.is_file():
        return None
    try:
        with open(entry, "rb") as f:
            mapped = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        if mapped[: len(_MAGIC)] != _MAGIC:
            return None
        size = int.from_bytes(mapped[len(_MAGIC) : len(_MAGIC) + 8], "little")
        head = json.loads(bytes(mapped[len(_MAGIC) + 8 : len(_MAGIC) + 8 + size]).decode("utf-8"))
        base = _data_start(size)
        arrays = {
            name: np.frombuffer(mapped, np.dtype(a["dtype"]), math.prod(a["shape"]), base + a["offset"]).reshape(
                a["shape"]
            )
            for name, a in head["arrays"].items()
        }
        return arrays, float(head["rate"]), str(head["info"]), str(head["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return None  # a damaged or truncated entry is decoded again and replaced


def store(path: Path, arrays: dict[str, np.ndarray], rate: float, info: str, sha256: str) -> None:
    entry = _entry(path)
    if entry is None:
        return
    layout, end = {}, 0
    for name, a in arrays.items():
        layout[name] = {"dtype": a.dtype.str, "shape": list(a.shape), "offset": end}
        end += -(-a.nbytes // _ALIGN) * _ALIGN
    text = json.dumps({"rate": rate, "info": info, "sha256": sha256, "arrays": layout}).encode("utf-8")
    base = _data_start(len(text))
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=entry.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as out:
            out.write(_MAGIC + len(text).to_bytes(8, "little") + text)
            for name, a in arrays.items():
                out.seek(base + layout[name]["offset"])
                out.write(np.ascontiguousarray(a).tobytes())
            out.truncate(base + end)
        os.replace(tmp, entry)
    except OSError:
        pass
