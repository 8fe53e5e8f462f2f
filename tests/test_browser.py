"""End to end: report.html in a real headless Chromium, driven over the DevTools protocol.

Checks that every figure image decoded, that the page logged no console error or exception, that it
requested nothing but itself and data: URIs (self-contained, no network), and saves a full-page
screenshot. The report is built from a real results store that the engine filled (Madgwick, Mahony
and the baselines on three trials), so the whole chain store → summary → figures → HTML is exercised;
a deliberately broken page shows that each check can fail.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import pytest
import websocket  # websocket-client, a dev dependency

pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--remote-debugging-port=0",
]
SCREENSHOT_DIR = Path(os.environ.get("BROADBENCH_SCREENSHOT_DIR", tempfile.gettempdir()))


class DevTools:
    """A minimal Chrome DevTools Protocol client over one websocket, flat sessions."""

    def __init__(self, url: str):
        self.ws = websocket.create_connection(url, timeout=60, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        self.ws.send(json.dumps(msg))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str, session: str, timeout: float = 60.0) -> dict:
        def match(e: dict) -> bool:
            return e.get("method") == method and e.get("sessionId") == session

        for e in self.events:
            if match(e):
                return e
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            e = json.loads(self.ws.recv())
            self.events.append(e)
            if match(e):
                return e
        raise TimeoutError(method)

    def session_events(self, session: str, method: str) -> list[dict]:
        return [e for e in self.events if e.get("sessionId") == session and e.get("method") == method]

    def close(self) -> None:
        self.ws.close()


@pytest.fixture(scope="module")
def chromium():
    if not Path(CHROMIUM).exists():
        pytest.fail("chromium is not installed: run `make browser` (make test does it)")
    profile = tempfile.mkdtemp(prefix="broadbench-chromium-")
    proc = subprocess.Popen(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line and proc.poll() is not None:
                break
            m = re.search(r"DevTools listening on (ws://\S+)", line)
            url = m[1] if m else None
        assert url, "chromium did not start its DevTools endpoint"
        tools = DevTools(url)
        yield tools
        tools.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory, env_data):
    from broadbench.reports import build_report
    from reports_support import fill_store

    tmp = tmp_path_factory.mktemp("browser")
    store = fill_store(tmp / "results.sqlite", env_data)
    build_report(store, None, tmp / "report", data=env_data.root, formats=("svg",))
    return tmp / "report"


def load_page(tools: DevTools, path: Path) -> tuple[str, dict]:
    target = tools.call("Target.createTarget", url="about:blank")["targetId"]
    session = tools.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
    for domain in ("Page", "Runtime", "Log", "Network"):
        tools.call(f"{domain}.enable", session)
    tools.call("Emulation.setDeviceMetricsOverride", session, width=1280, height=900, deviceScaleFactor=1, mobile=False)
    tools.call("Page.navigate", session, url=path.resolve().as_uri())
    tools.wait_for("Page.loadEventFired", session)
    state = tools.call(
        "Runtime.evaluate",
        session,
        returnByValue=True,
        awaitPromise=True,
        expression="""
        Promise.all(Array.from(document.images).map(i => i.decode().then(() => true, () => false)))
          .then(decoded => ({
            images: Array.from(document.images).map((i, k) => ({alt: i.alt, decoded: decoded[k],
                     width: i.naturalWidth, height: i.naturalHeight, shown: i.getBoundingClientRect().width})),
            figures: document.querySelectorAll('figure').length,
            height: document.documentElement.scrollHeight,
            text: document.body.innerText}))""",
    )["result"]["value"]
    return session, state


def problems(tools: DevTools, session: str, state: dict, page: Path) -> dict[str, list]:
    """What makes a page fail: figures that did not decode, console errors, requests beyond itself."""
    errors = tools.session_events(session, "Runtime.exceptionThrown")
    errors += [
        e
        for e in tools.session_events(session, "Runtime.consoleAPICalled")
        if e["params"]["type"] in ("error", "assert")
    ]
    errors += [e for e in tools.session_events(session, "Log.entryAdded") if e["params"]["entry"]["level"] == "error"]
    requested = [e["params"]["request"]["url"] for e in tools.session_events(session, "Network.requestWillBeSent")]
    return {
        "broken": [
            i for i in state["images"] if not (i["decoded"] and i["width"] > 0 and i["height"] > 0 and i["shown"] > 0)
        ],
        "errors": errors,
        "requests": [u for u in requested if not (u == page.resolve().as_uri() or u.startswith("data:"))],
    }


def test_report_renders_in_chromium(chromium, report_dir):
    html = report_dir / "report.html"
    session, state = load_page(chromium, html)

    assert state["figures"] >= 6 and len(state["images"]) == state["figures"]
    assert problems(chromium, session, state, html) == {"broken": [], "errors": [], "requests": []}
    assert "3 of 39 trials" in state["text"]
    assert "Provenance" in state["text"] and "Leaderboard" in state["text"]

    chromium.call(
        "Emulation.setDeviceMetricsOverride",
        session,
        width=1280,
        height=min(state["height"], 16000),
        deviceScaleFactor=1,
        mobile=False,
    )
    shot = chromium.call("Page.captureScreenshot", session, format="png", captureBeyondViewport=True)["data"]
    png = base64.b64decode(shot)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000  # a blank page compresses to a few kB
    SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
    (SCREENSHOT_DIR / "broadbench-report-screenshot.png").write_bytes(png)


def test_the_checks_catch_a_broken_page(chromium, tmp_path):
    """A figure that does not decode, a console error and a request off the page are each reported
    (the request goes to a closed loopback port: nothing leaves the machine)."""
    page = tmp_path / "broken.html"
    page.write_text(
        '<!DOCTYPE html><html><body><figure><img src="data:image/svg+xml;base64,bm90IGFuIHN2Zw==" '
        'alt="bad"></figure><img src="http://127.0.0.1:9/x.png" alt="remote">'
        '<script>console.error("boom")</script></body></html>',
        encoding="utf-8",
    )
    session, state = load_page(chromium, page)
    found = problems(chromium, session, state, page)
    assert {i["alt"] for i in found["broken"]} == {"bad", "remote"}
    assert any("boom" in json.dumps(e) for e in found["errors"])
    assert found["requests"] == ["http://127.0.0.1:9/x.png"]
