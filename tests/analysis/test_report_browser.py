"""The report in a real browser: Debian's Chromium, headless, driven over the DevTools protocol.

What a reader would see is checked where it is decided, in the browser's own layout: no console
errors or exceptions; every ``<math>`` has a non-empty box; fences around tables and fractions
stretch to their content (a bracket taller than a line of text: the page's math font has a MATH
table); accents sit above their base, not beside it; no equation box needs a vertical scrollbar;
every image decodes to its stated size; the method's headings are all distinct. A full-page
screenshot is kept as an artefact (its path is printed and recorded as a test property).

Skipped, with the reason, where no Chromium binary or no ``websocket-client`` exists; CI's
``.ci/run`` installs Debian's ``chromium`` package so that it runs there.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

from xsarm_twist.analysis.analyze import complete_analysis, summarize_recording
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.analysis.report import write_report

pytestmark = pytest.mark.timeout(180)

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
ARTIFACTS = Path(__file__).resolve().parents[2] / "runs" / "test-artifacts"
WIDTH, HEIGHT = 1280, 900


def _browser() -> str:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip(f"no Chromium binary on PATH (looked for {', '.join(BROWSERS)}); "
                "Debian: apt-get install -y chromium (.ci/run does)")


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
def browser(tmp_path_factory):
    """A headless Chromium with remote debugging on loopback; yields the DevTools port."""
    binary = _browser()
    pytest.importorskip("websocket", reason="websocket-client (requirements/test.txt) is needed to drive Chromium")
    profile = tmp_path_factory.mktemp("chromium-profile")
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
        try:
            os.killpg(proc.pid, signal.SIGTERM)  # the browser and its renderer/zygote children, all ours
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


@pytest.fixture(scope="module", params=["handout", "circle"])
def page(request, browser, tmp_path_factory):
    """A demo's report loaded in a page; yields (DevTools client, report path). ``handout``: the
    handout dance's analysis rendered here; ``circle``: the report the demo wrote for the circle
    dance (twist segments: two more figures and the resolved-rate method)."""
    if request.param == "circle":
        report = request.getfixturevalue("circle_run")[0] / "report.html"
    else:
        demo_run = request.getfixturevalue("demo_run")
        rec = read_recording(demo_run / "run.mcap")
        demo = json.loads((demo_run / "summary.json").read_text())
        analysis = summarize_recording(rec, estimator=demo["estimator"], qdot_source=demo["qdot_source"],
                                       profile=demo["profile"])
        out = tmp_path_factory.mktemp("browser-report")
        report = write_report(complete_analysis(analysis, out_dir=out), out)
    with urllib.request.urlopen(f"http://127.0.0.1:{browser}/json/list", timeout=10) as r:
        targets = [t for t in json.load(r) if t.get("type") == "page"]
    assert targets, "no page target in the browser"
    dt = DevTools(targets[0]["webSocketDebuggerUrl"])
    try:
        for domain in ("Runtime", "Log", "Page"):
            dt.call(f"{domain}.enable")
        dt.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1, mobile=False)
        dt.call("Page.navigate", url=report.as_uri())
        dt.wait_for("Page.loadEventFired", 60)
        dt.evaluate("document.fonts.ready.then(() => true)")
        yield dt, report
    finally:
        dt.close()


def test_no_console_errors_or_exceptions(page):
    dt, _ = page
    dt.evaluate("new Promise(r => setTimeout(() => r(true), 200))")  # late messages, if any
    problems = []
    for ev in dt.events:
        m, p = ev.get("method"), ev.get("params", {})
        if m == "Runtime.exceptionThrown":
            problems.append(p["exceptionDetails"].get("text", "exception"))
        elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            problems.append(str(p.get("args")))
        elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
            problems.append(p["entry"].get("text", ""))
    assert problems == []


def test_every_math_element_has_a_box(page):
    dt, _ = page
    boxes = dt.evaluate("[...document.querySelectorAll('math')].map(m => { const r = m.getBoundingClientRect();"
                        " return [r.width, r.height, m.closest('div,td,p')?.previousElementSibling?.textContent"
                        " || ''] })")
    assert len(boxes) >= 15
    empty = [b for b in boxes if not (b[0] > 0 and b[1] > 0)]
    assert empty == []


def test_fences_stretch_and_accents_sit_on_their_base(page):
    dt, _ = page
    # a bracket beside a table must be about as tall as the table, and far taller than one line
    fences = dt.evaluate("""
      [...document.querySelectorAll('mtable')].map(t => {
        const prev = t.previousElementSibling, next = t.nextElementSibling;
        const h = t.getBoundingClientRect().height;
        const line = parseFloat(getComputedStyle(t).fontSize);
        return [prev ? prev.getBoundingClientRect().height : 0, next ? next.getBoundingClientRect().height : 0,
                h, line];
      })""")
    assert len(fences) >= 6
    for left, right, table, line in fences:
        if table > 2.5 * line:  # a matrix of several rows
            assert left > 0.8 * table and right > 0.8 * table, (left, right, table, line)
    # the dot of q̇, Ṫ, Ṙ, ṗ: an accent box above its base, horizontally within it
    accents = dt.evaluate("""
      [...document.querySelectorAll('mover[accent="true"]')].map(m => {
        const [base, acc] = m.children; const b = base.getBoundingClientRect(), a = acc.getBoundingClientRect();
        const ink = acc.textContent;
        return [ink, a.bottom <= b.top + 0.35 * b.height, a.left + a.width / 2 >= b.left - 1,
                a.left + a.width / 2 <= b.right + 1, a.width > 0 && a.height > 0];
      })""")
    assert len(accents) >= 10
    bad = [a for a in accents if not all(a[1:])]
    assert bad == []


def test_no_equation_needs_a_vertical_scrollbar(page):
    dt, _ = page
    overflow = dt.evaluate("[...document.querySelectorAll('.eq')].filter(e => e.scrollHeight > e.clientHeight + 1)"
                           ".map(e => e.previousElementSibling?.previousElementSibling?.textContent)")
    assert overflow == []
    style = dt.evaluate("[...new Set([...document.querySelectorAll('.eq')].map(e => getComputedStyle(e).overflowY))]")
    assert style == ["hidden"]


def test_images_decode_to_their_stated_size(page):
    dt, _ = page
    imgs = dt.evaluate("""
      Promise.all([...document.images].map(async i => { try { await i.decode(); } catch (e) { return [i.alt, 0, 0,
        i.width, i.height]; } return [i.alt, i.naturalWidth, i.naturalHeight, +i.getAttribute('width'),
        +i.getAttribute('height')]; }))""")
    assert len(imgs) >= 5
    for alt, nw, nh, w, h in imgs:
        assert nw > 0 and (nw, nh) == (w, h), alt
        assert "<" not in alt and "&" not in alt  # alt text is plain text, not escaped markup


def test_method_headings_are_distinct(page):
    dt, _ = page
    heads = dt.evaluate("[...document.querySelectorAll('h3')].map(h => h.textContent)")
    assert len(heads) == len(set(heads)), sorted(h for h in heads if heads.count(h) > 1)


def test_screenshot_is_kept(page, record_property):
    dt, report = page
    height = int(dt.evaluate("Math.ceil(document.documentElement.scrollHeight)"))
    shot = dt.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                   clip={"x": 0, "y": 0, "width": WIDTH, "height": height, "scale": 1})
    data = base64.b64decode(shot["data"])
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / ("report-chromium.png" if "circle" not in str(report.parent.name) else
                        "report-chromium-circle.png")
    path.write_bytes(data)
    record_property("screenshot", str(path))
    print(f"\nscreenshot of {report.name} in headless Chromium: {path}")
