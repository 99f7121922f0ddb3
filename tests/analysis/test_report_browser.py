"""The report in a real browser: Debian's Chromium, headless, driven over the DevTools protocol.

What a reader would see is checked where it is decided, in the browser's own layout: no console
errors or exceptions; every ``<math>`` has a non-empty box; fences around tables and fractions
stretch to their content (a bracket taller than a line of text: the page's math font has a MATH
table); accents sit above their base, not beside it; no equation box needs a vertical scrollbar;
every image decodes to its stated size; the method's headings are all distinct. A full-page
screenshot is kept as an artefact, ``runs/test-artifacts/report-chromium.png`` (its path is printed
and recorded as a test property). The checks are shared with the Firefox test
(``test_report_firefox.py``) in :mod:`tests.analysis.report_browser_checks`; this module only
drives Chromium (``Runtime.evaluate``, ``Page.navigate``, ``Page.captureScreenshot``).

Skipped, with the reason, where no Chromium binary or no ``websocket-client`` exists; CI's
``.ci/run`` installs Debian's ``chromium`` package so that it runs there.
"""

from __future__ import annotations

import base64
import json
import subprocess
import time
import urllib.request

import pytest

from tests.analysis.report_browser_checks import (
    FONTS_READY_JS,
    HEIGHT,
    PAGE_SIZE_JS,
    WIDTH,
    ReportInBrowser,
    find_browser,
    fresh_profile,
    stop_browser,
)

pytestmark = pytest.mark.timeout(180)

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")


def _browser() -> str:
    return find_browser(BROWSERS, "chromium")


class DevTools:
    """A minimal Chrome DevTools Protocol client over one page's websocket."""

    def __init__(self, url: str):
        import websocket

        self.ws = websocket.create_connection(url, timeout=30, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, **params) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def wait_for(self, method: str, timeout_s: float = 30.0) -> dict:
        deadline = time.monotonic() + timeout_s
        for ev in self.events:
            if ev.get("method") == method:
                return ev
        while time.monotonic() < deadline:
            msg = json.loads(self.ws.recv())
            self.events.append(msg)
            if msg.get("method") == method:
                return msg
        raise TimeoutError(method)

    def evaluate(self, expression: str):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(r["exceptionDetails"])
        return r["result"].get("value")

    def close(self) -> None:
        self.ws.close()


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium with remote debugging on loopback; yields the DevTools port."""
    binary = _browser()
    pytest.importorskip("websocket", reason="websocket-client (requirements/test.txt) is needed to drive Chromium")
    profile = fresh_profile("xsarm-chromium-")
    cmd = [binary, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-extensions", "--disable-default-apps", "--hide-scrollbars", "--mute-audio",
           f"--user-data-dir={profile}", "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
           f"--window-size={WIDTH},{HEIGHT}", "about:blank"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 60
        while not (port_file.is_file() and port_file.read_text().strip()):
            if proc.poll() is not None:
                pytest.fail(f"{binary} exited with {proc.returncode} before opening its DevTools port")
            if time.monotonic() > deadline:
                pytest.fail(f"{binary} did not open its DevTools port within 60 s")
            time.sleep(0.1)
        yield int(port_file.read_text().split()[0])
    finally:
        stop_browser(proc, profile)  # the browser and its renderer/zygote children, all ours; the profile


class ChromiumPage:
    """The report in Chromium's page, presented to the shared checks (see ``report_browser_checks.Page``)."""

    browser = "chromium"

    def __init__(self, dt: DevTools, version: str, report: str):
        self.dt, self.version, self.report = dt, version, report

    def evaluate(self, expression: str):
        return self.dt.evaluate(expression)

    def console_problems(self) -> list[str]:
        problems = []
        for ev in self.dt.events:
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.exceptionThrown":
                problems.append(p["exceptionDetails"].get("text", "exception"))
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                problems.append(str(p.get("args")))
            elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
                problems.append(p["entry"].get("text", ""))
        return problems

    def screenshot(self) -> bytes:
        size = self.dt.evaluate(PAGE_SIZE_JS)
        shot = self.dt.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                            clip={"x": 0, "y": 0, "width": size[0], "height": size[1], "scale": 1})
        return base64.b64decode(shot["data"])


@pytest.fixture(scope="module")
def page(browser, browser_report):
    """A demo's report (handout, circle) loaded in a page; yields a :class:`ChromiumPage`."""
    name, report = browser_report
    with urllib.request.urlopen(f"http://127.0.0.1:{browser}/json/list", timeout=10) as r:
        targets = [t for t in json.load(r) if t.get("type") == "page"]
    with urllib.request.urlopen(f"http://127.0.0.1:{browser}/json/version", timeout=10) as r:
        version = json.load(r).get("Browser", "chromium")  # "HeadlessChrome/156.0.…"
    assert targets, "no page target in the browser"
    dt = DevTools(targets[0]["webSocketDebuggerUrl"])
    try:
        for domain in ("Runtime", "Log", "Page"):
            dt.call(f"{domain}.enable")
        dt.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1, mobile=False)
        dt.call("Page.navigate", url=report.as_uri())
        dt.wait_for("Page.loadEventFired", 60)
        dt.evaluate(FONTS_READY_JS)
        yield ChromiumPage(dt, version, name)
    finally:
        dt.close()


class TestChromium(ReportInBrowser):
    """The shared report checks in Chromium."""
