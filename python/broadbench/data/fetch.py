"""Verified download of the BROAD dataset from its public git repository.

Every file is checked against its git blob SHA-1 from the packaged ``manifest.tsv`` (the same hash
git itself uses, so the list can be regenerated with ``git ls-tree``). Downloads go to
``<file>.part`` and resume from there with an HTTP Range request; only a verified file is renamed
into place, so a truncated or corrupted download is never used.
"""

from __future__ import annotations

import csv
import hashlib
import os
import urllib.error
import urllib.request
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

from broadbench.errors import FetchError, IntegrityError

DEFAULT_BASE_URL = "https://raw.githubusercontent.com/dlaidig/broad/main/"
BASE_URL_ENV = "BROADBENCH_BASE_URL"
FORMATS = {"hdf5": "data_hdf5/", "mat": "data_mat/"}
_CHUNK = 1 << 16


@dataclass(frozen=True)
class ManifestEntry:
    path: str
    git_sha1: str
    size: int | None


@dataclass
class FetchReport:
    dest: Path
    downloaded: list[str] = field(default_factory=list)
    already_present: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed

    def to_json(self) -> dict:
        return {
            "dest": str(self.dest),
            "downloaded": self.downloaded,
            "already_present": self.already_present,
            "failed": self.failed,
            "ok": self.ok,
        }


def load_manifest(path: str | Path | None = None) -> list[ManifestEntry]:
    text = Path(path).read_text() if path else files("broadbench.data").joinpath("manifest.tsv").read_text()
    rows = csv.DictReader(text.splitlines(), delimiter="\t")
    return [
        ManifestEntry(r["path"], r["git_blob_sha1"], int(r["size_bytes"]) if r.get("size_bytes") else None)
        for r in rows
    ]


def git_blob_sha1(path: Path) -> str:
    """SHA-1 of ``b"blob <size>\\0" + content``: git's object id of the file."""
    h = hashlib.sha1(f"blob {path.stat().st_size}\0".encode())
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verify_file(path: Path, entry: ManifestEntry) -> None:
    """Raises IntegrityError unless ``path`` has the manifest's size and git blob SHA-1."""
    if entry.size is not None and path.stat().st_size != entry.size:
        raise IntegrityError(
            f"size {path.stat().st_size} bytes, expected {entry.size} (truncated or wrong file)", where=entry.path
        )
    digest = git_blob_sha1(path)
    if digest != entry.git_sha1:
        raise IntegrityError(
            f"git blob SHA-1 {digest}, expected {entry.git_sha1} (corrupted download)", where=entry.path
        )


def select_entries(
    manifest: Iterable[ManifestEntry], formats: Iterable[str], trials: set[str] | None
) -> list[ManifestEntry]:
    prefixes = tuple(FORMATS[f] for f in formats)
    chosen = []
    for e in manifest:
        if not e.path.startswith(prefixes):
            continue
        stem = Path(e.path).stem
        if e.path.endswith("trials.json") or trials is None or stem in trials:
            chosen.append(e)
    return chosen


def _download(url: str, part: Path, on_bytes: Callable[[int], None], timeout: float) -> None:
    offset = part.stat().st_size if part.exists() else 0
    request = urllib.request.Request(url, headers={"Range": f"bytes={offset}-"} if offset else {})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            # 206: the server resumes at `offset`; 200: it ignored the range, so start over.
            mode = "ab" if offset and response.status == 206 else "wb"
            if mode == "wb":
                on_bytes(-offset)
            with open(part, mode) as out:
                while block := response.read(_CHUNK):
                    out.write(block)
                    on_bytes(len(block))
                out.flush()
                os.fsync(out.fileno())
    except urllib.error.HTTPError as e:
        if e.code == 416 and offset:  # range beyond the end: the .part is complete (or too long)
            return
        raise FetchError(f"HTTP {e.code} for {url}", hint="check --base-url; the file may have moved") from None
    except (urllib.error.URLError, TimeoutError, ConnectionError) as e:
        reason = getattr(e, "reason", e)
        raise FetchError(
            f"cannot download {url} ({reason})",
            hint="check the network, or copy a BROAD folder and set BROADBENCH_DATA; rerun to resume",
        ) from None


def fetch(
    dest: str | Path,
    *,
    formats: Iterable[str] = ("hdf5",),
    trials: set[str] | None = None,
    base_url: str | None = None,
    manifest: list[ManifestEntry] | None = None,
    progress: Callable[[str, int, int | None], None] | None = None,
    timeout: float = 60.0,
) -> FetchReport:
    """Downloads the selected files into ``dest`` (mirroring the repository layout), verifying each.

    Files already present and valid are kept. A file that fails verification after a resumed
    download is fetched once more from scratch; if it fails again it is reported, never installed.
    """
    dest = Path(dest)
    base_url = base_url or os.environ.get(BASE_URL_ENV) or DEFAULT_BASE_URL
    base_url = base_url if base_url.endswith("/") else base_url + "/"
    report = FetchReport(dest)
    for entry in select_entries(manifest or load_manifest(), formats, trials):
        target = dest / entry.path
        if target.exists():
            try:
                verify_file(target, entry)
                report.already_present.append(entry.path)
                continue
            except IntegrityError:
                target.unlink()
        target.parent.mkdir(parents=True, exist_ok=True)
        part = target.with_name(target.name + ".part")

        def tick(n: int, p: str = entry.path, size: int | None = entry.size) -> None:
            if progress:
                progress(p, n, size)

        try:
            for attempt in range(2):
                resumed = part.exists()
                _download(base_url + entry.path, part, tick, timeout)
                try:
                    verify_file(part, entry)
                    break
                except IntegrityError:
                    part.unlink()
                    if attempt == 1 or not resumed:
                        raise
            os.replace(part, target)
            report.downloaded.append(entry.path)
        except (IntegrityError, FetchError) as e:
            report.failed[entry.path] = e.one_line()
            if isinstance(e, FetchError) and not report.downloaded and not report.already_present:
                raise  # offline or wrong URL: nothing will work, stop at the first file
    return report


def verify_folder(root: str | Path, manifest: list[ManifestEntry] | None = None) -> dict[str, str]:
    """Checks every manifest file present under ``root``; returns path → "ok" or the problem."""
    root = Path(root)
    status = {}
    for entry in manifest or load_manifest():
        p = root / entry.path
        if p.exists():
            try:
                verify_file(p, entry)
                status[entry.path] = "ok"
            except IntegrityError as e:
                status[entry.path] = e.problem
    return status
