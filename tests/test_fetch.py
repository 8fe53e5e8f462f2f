"""The verified downloader against a local HTTP server on loopback (never the internet).

The server serves a copy of a few BROAD files, one corrupted and one truncated, and honours Range
requests like a real static host, so resuming is exercised too.
"""

from __future__ import annotations

import http.server
import shutil
import threading
from functools import partial
from pathlib import Path
from typing import ClassVar

import pytest

from broadbench.cli.main import run
from broadbench.data import Dataset
from broadbench.data.fetch import fetch, git_blob_sha1, load_manifest, verify_folder
from broadbench.errors import FetchError

GOOD = "data_hdf5/02_undisturbed_slow_rotation_B.hdf5"
CORRUPT = "data_hdf5/03_undisturbed_slow_rotation_C.hdf5"
TRUNCATED = "data_hdf5/05_undisturbed_slow_rotation_with_breaks_B.hdf5"
INDEX = "data_hdf5/trials.json"


class RangeHandler(http.server.SimpleHTTPRequestHandler):
    requests_seen: ClassVar[list] = []

    def log_message(self, *args):
        pass

    def do_GET(self):
        RangeHandler.requests_seen.append((self.path, self.headers.get("Range")))
        path = Path(self.translate_path(self.path))
        if not path.is_file():
            return self.send_error(404)
        data = path.read_bytes()
        start = 0
        if (rng := self.headers.get("Range")) and rng.startswith("bytes="):
            start = int(rng[6:].split("-")[0])
            if start >= len(data):
                return self.send_error(416)
            self.send_response(206)
            self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
        else:
            self.send_response(200)
        self.send_header("Content-Length", str(len(data) - start))
        self.end_headers()
        self.wfile.write(data[start:])


@pytest.fixture()
def server(tmp_path, data_dir):
    root = tmp_path / "mirror"
    for rel in (GOOD, CORRUPT, TRUNCATED, INDEX):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(data_dir / rel, root / rel)
    corrupt = bytearray((root / CORRUPT).read_bytes())
    corrupt[len(corrupt) // 2] ^= 0xFF
    (root / CORRUPT).write_bytes(bytes(corrupt))
    (root / TRUNCATED).write_bytes((root / TRUNCATED).read_bytes()[:100_000])
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), partial(RangeHandler, directory=str(root)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    RangeHandler.requests_seen = []
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()


def _manifest(*paths):
    return [e for e in load_manifest() if e.path in paths]


def test_packaged_manifest_matches_the_real_files(data_dir):
    manifest = load_manifest()
    assert len(manifest) == 80 and sum(e.path.endswith(".hdf5") for e in manifest) == 39
    assert verify_folder(data_dir) and set(verify_folder(data_dir).values()) == {"ok"}
    assert git_blob_sha1(data_dir / GOOD) == next(e.git_sha1 for e in manifest if e.path == GOOD)


def test_good_file_installed_bad_ones_never(server, tmp_path):
    dest = tmp_path / "dest"
    report = fetch(dest, base_url=server, manifest=_manifest(GOOD, CORRUPT, TRUNCATED, INDEX))
    assert sorted(report.downloaded) == sorted([GOOD, INDEX])
    assert set(report.failed) == {CORRUPT, TRUNCATED}
    assert "git blob SHA-1" in report.failed[CORRUPT] and "truncated" in report.failed[TRUNCATED]
    assert not (dest / CORRUPT).exists() and not (dest / TRUNCATED).exists()
    assert not list(dest.rglob("*.part"))
    ds = Dataset.open(dest)
    assert [e.name for e in ds.present] == ["02_undisturbed_slow_rotation_B"]
    assert ds.load("2").n_samples == 53240


def test_second_run_keeps_verified_files(server, tmp_path):
    dest = tmp_path / "dest"
    fetch(dest, base_url=server, manifest=_manifest(GOOD, INDEX))
    RangeHandler.requests_seen.clear()
    report = fetch(dest, base_url=server, manifest=_manifest(GOOD, INDEX))
    assert sorted(report.already_present) == sorted([GOOD, INDEX]) and not RangeHandler.requests_seen


def test_resumes_from_partial_download(server, tmp_path, data_dir):
    dest = tmp_path / "dest"
    part = dest / (GOOD + ".part")
    part.parent.mkdir(parents=True)
    part.write_bytes((data_dir / GOOD).read_bytes()[:1_000_000])
    report = fetch(dest, base_url=server, manifest=_manifest(GOOD))
    assert report.downloaded == [GOOD]
    assert RangeHandler.requests_seen[0][1] == "bytes=1000000-"
    assert git_blob_sha1(dest / GOOD) == _manifest(GOOD)[0].git_sha1


def test_corrupt_partial_download_is_restarted(server, tmp_path):
    dest = tmp_path / "dest"
    part = dest / (GOOD + ".part")
    part.parent.mkdir(parents=True)
    part.write_bytes(b"garbage" * 1000)
    report = fetch(dest, base_url=server, manifest=_manifest(GOOD))
    assert report.downloaded == [GOOD] and [r for _, r in RangeHandler.requests_seen] == ["bytes=7000-", None]


def test_offline_is_one_clear_error(tmp_path):
    with pytest.raises(FetchError, match=r"cannot download http://127.0.0.1:9/"):
        fetch(tmp_path, base_url="http://127.0.0.1:9/", manifest=_manifest(GOOD), timeout=5)


def test_cli_fetch_exit_codes(server, tmp_path, capsys):
    dest = tmp_path / "cli"
    rc = run(["data", "fetch", "--data", str(dest), "--base-url", server, "--trials", "2,3", "--json"])
    out = capsys.readouterr()
    assert rc == 2 and '"ok": false' in out.out and CORRUPT in out.out
    assert (dest / GOOD).exists()
    assert run(["data", "fetch", "--data", str(dest), "--base-url", server, "--trials", "2"]) == 0
    assert run(["data", "fetch", "--data", str(tmp_path / "x"), "--base-url", "http://127.0.0.1:9/"]) == 2
    assert "error: cannot download" in capsys.readouterr().err
