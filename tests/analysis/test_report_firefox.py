"""The report in a real browser: Firefox ESR (Debian's package), headless, driven over WebDriver BiDi.

No geckodriver (Debian 12 does not package it): Firefox's own remote agent is started with
``--remote-debugging-port 0`` in a fresh profile, writes the port it chose to
``WebDriverBiDiServer.json`` in the profile, and this module speaks WebDriver BiDi to
``ws://127.0.0.1:PORT/session`` with websocket-client. Commands used: ``session.new``,
``session.subscribe`` (``log.entryAdded``), ``browsingContext.getTree``,
``browsingContext.setViewport``, ``browsingContext.navigate`` (``wait: "complete"``),
``script.evaluate``, ``browsingContext.captureScreenshot`` (``origin: "document"``),
``session.end``. Debian 12's firefox-esr 153.9.0 has all of them (its agent speaks only BiDi: CDP is
off by default); ``origin: "document"`` captures the whole page at its layout width, the viewport
less the scrollbar. The checks are those of the Chromium test, shared in
:mod:`tests.analysis.report_browser_checks`.

The profile's ``user.js`` keeps Firefox off the network (no updates, telemetry, remote settings,
captive-portal or connectivity probes), on top of the preferences the remote agent applies itself.
Skipped, with the reason, where no Firefox binary or no ``websocket-client`` exists; CI's
``.ci/run`` installs Debian's ``firefox-esr`` package so that it runs there.
"""

from __future__ import annotations

import base64
import json
import os
import subprocess
import time

import pytest

from tests.analysis.report_browser_checks import (
    FONTS_READY_JS,
    HEIGHT,
    WIDTH,
    ReportInBrowser,
    find_browser,
    fresh_profile,
    stop_browser,
)

pytestmark = pytest.mark.timeout(180)

BROWSERS = ("firefox-esr", "firefox")

# user.js of the throw-away profile: nothing leaves the machine, nothing asks a question
USER_JS = "\n".join(f'user_pref("{k}", {json.dumps(v)});' for k, v in {
    "app.update.disabledForTesting": True,
    "app.update.auto": False,
    "app.normandy.enabled": False,
    "app.normandy.api_url": "",
    "app.shield.optoutstudies.enabled": False,
    "browser.shell.checkDefaultBrowser": False,
    "browser.startup.homepage_override.mstone": "ignore",
    "browser.aboutwelcome.enabled": False,
    "browser.safebrowsing.malware.enabled": False,
    "browser.safebrowsing.phishing.enabled": False,
    "browser.safebrowsing.downloads.enabled": False,
    "browser.safebrowsing.blockedURIs.enabled": False,
    "browser.region.network.url": "",
    "browser.search.update": False,
    "browser.topsites.contile.enabled": False,
    "browser.newtabpage.enabled": False,
    "datareporting.policy.dataSubmissionEnabled": False,
    "datareporting.healthreport.uploadEnabled": False,
    "toolkit.telemetry.enabled": False,
    "toolkit.telemetry.server": "data:,",
    "messaging-system.rsexperimentloader.enabled": False,
    "services.settings.server": "data:,#remote-settings-dummy/v1",
    "extensions.update.enabled": False,
    "extensions.getAddons.cache.enabled": False,
    "extensions.systemAddon.update.enabled": False,
    "network.captive-portal-service.enabled": False,
    "network.connectivity-service.enabled": False,
    "network.dns.disablePrefetch": True,
    "network.prefetch-next": False,
    "dom.push.connection.enabled": False,
    "geo.provider.network.url": "",
    "media.gmp-manager.url": "",
}.items()) + "\n"


def _firefox() -> str:
    return find_browser(BROWSERS, "firefox-esr")


class BiDi:
    """A minimal WebDriver BiDi client over the remote agent's session websocket."""

    def __init__(self, url: str):
        import websocket

        # the remote agent refuses a handshake that carries an Origin header it was not told to allow
        self.ws = websocket.create_connection(url, timeout=30, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []

    def call(self, method: str, **params) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("type") == "event":
                self.events.append(msg)
            elif msg.get("id") == self.next_id:
                if msg.get("type") == "error":
                    raise RuntimeError(f"{method}: {msg.get('error')}: {msg.get('message')}")
                return msg.get("result", {})

    def close(self) -> None:
        self.ws.close()


class FirefoxPage:
    """The report in Firefox's first tab, presented to the shared checks (see ``report_browser_checks.Page``)."""

    browser = "firefox"

    def __init__(self, bidi: BiDi, context: str, version: str, report: str):
        self.bidi, self.context, self.version, self.report = bidi, context, version, report

    def evaluate(self, expression: str):
        # a JSON string crosses the protocol unchanged (BiDi's own value serialisation needs decoding)
        r = self.bidi.call("script.evaluate", expression=f"(async () => JSON.stringify(await ({expression})))()",
                           target={"context": self.context}, awaitPromise=True, resultOwnership="none")
        if r.get("type") == "exception":
            raise RuntimeError(r["exceptionDetails"].get("text", "exception"))
        return json.loads(r["result"]["value"])

    def console_problems(self) -> list[str]:
        # log.entryAdded: type "console" (console.error, console.assert) or "javascript" (uncaught errors)
        return [f"{e['params'].get('type')}: {e['params'].get('text')}" for e in self.bidi.events
                if e.get("method") == "log.entryAdded" and e["params"].get("level") == "error"]

    def screenshot(self) -> bytes:
        r = self.bidi.call("browsingContext.captureScreenshot", context=self.context, origin="document",
                           format={"type": "image/png"})
        return base64.b64decode(r["data"])


@pytest.fixture(scope="module")
def firefox():
    """A headless Firefox with its WebDriver BiDi agent on loopback; yields its session websocket URL."""
    binary = _firefox()
    pytest.importorskip("websocket", reason="websocket-client (requirements/test.txt) is needed to drive Firefox")
    profile = fresh_profile("xsarm-firefox-")
    (profile / "user.js").write_text(USER_JS)
    # its cache folder inside the profile too, so nothing is left in ~/.cache when the profile goes
    env = dict(os.environ, MOZ_CRASHREPORTER_DISABLE="1", MOZ_HEADLESS="1", XDG_CACHE_HOME=str(profile / "cache"))
    cmd = [binary, "--headless", "--no-remote", "--profile", str(profile), "--remote-debugging-port", "0",
           "about:blank"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    try:
        port_file = profile / "WebDriverBiDiServer.json"
        deadline = time.monotonic() + 60
        port = None
        while port is None:
            if proc.poll() is not None:
                pytest.fail(f"{binary} exited with {proc.returncode} before opening its WebDriver BiDi port")
            if time.monotonic() > deadline:
                pytest.fail(f"{binary} did not open its WebDriver BiDi port within 60 s")
            try:
                port = int(json.loads(port_file.read_text())["ws_port"])
            except (OSError, ValueError, KeyError):  # not written yet, or half written
                time.sleep(0.1)
        yield f"ws://127.0.0.1:{port}/session"
    finally:
        stop_browser(proc, profile)


@pytest.fixture(scope="module")
def page(firefox, browser_report):
    """A demo's report (handout, circle) loaded in Firefox's first tab; yields a :class:`FirefoxPage`."""
    name, report = browser_report
    bidi = BiDi(firefox)
    try:
        caps = bidi.call("session.new", capabilities={"alwaysMatch": {"acceptInsecureCerts": False}})["capabilities"]
        version = f"{caps.get('browserName')} {caps.get('browserVersion')}"
        bidi.call("session.subscribe", events=["log.entryAdded"])
        context = bidi.call("browsingContext.getTree", maxDepth=0)["contexts"][0]["context"]
        bidi.call("browsingContext.setViewport", context=context, viewport={"width": WIDTH, "height": HEIGHT},
                  devicePixelRatio=1)
        bidi.call("browsingContext.navigate", context=context, url=report.as_uri(), wait="complete")
        ff = FirefoxPage(bidi, context, version, name)
        ff.evaluate(FONTS_READY_JS)
        yield ff
        try:
            bidi.call("session.end")
        except RuntimeError:  # the browser goes anyway
            pass
    finally:
        bidi.close()


class TestFirefox(ReportInBrowser):
    """The shared report checks in Firefox ESR."""
