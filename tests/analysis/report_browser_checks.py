"""The report's real-browser checks, written once and run in every browser that has a driver here.

Each browser's test module (``test_report_browser.py`` for Chromium over the DevTools protocol,
``test_report_firefox.py`` for Firefox over WebDriver BiDi) subclasses :class:`ReportInBrowser`
as ``Test<Browser>`` and provides a module fixture ``page`` yielding a :class:`Page`: the demo's
report loaded at ``WIDTH`` x ``HEIGHT`` CSS px, device scale 1, fonts ready. The checks below then
read what a reader would see from the browser's own layout:

- no console error or uncaught exception;
- every ``<math>`` has a non-empty box;
- fences around a matrix stretch to it (a bracket about as tall as the table, far taller than one
  line of text: the page's math font has a MATH table and the browser uses it);
- accents (the dots of q̇, Ṫ, Ṙ, ṗ and the hat of 𝒱̂) sit above their base and within it, and the
  ``<mover>`` is taller than its base alone;
- no display equation needs a vertical scrollbar;
- every image decodes to its stated size, and alt texts are plain text;
- the method's headings are all distinct;
- the prose (text outside ``<math>`` and ``<code>``) has no ASCII subscript ("J_s") and no combining
  accent, the dots of 𝒱̈ are an accent above its letter, fences sit within a tenth of an em of what
  they enclose, and no equation has a third-level script;
- a full-page screenshot is kept in ``runs/test-artifacts/report-<browser>[-circle].png`` (its path printed
  and recorded as a test property).

The JavaScript expressions return plain JSON values (arrays of numbers, strings, booleans), so each
driver's ``evaluate`` only has to hand back JSON.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path
from typing import Protocol

ARTIFACTS = Path(__file__).resolve().parents[2] / "runs" / "test-artifacts"
WIDTH, HEIGHT = 1280, 900
LATE_MESSAGES_JS = "new Promise(r => setTimeout(() => r(true), 200))"
FONTS_READY_JS = "document.fonts.ready.then(() => true)"
PAGE_SIZE_JS = "[document.documentElement.scrollWidth, Math.ceil(document.documentElement.scrollHeight)]"


class Page(Protocol):
    """One browser tab with the report loaded, as each driver presents it to the checks."""

    browser: str  # "chromium", "firefox": names the screenshot
    report: str  # which report: "handout" or "circle" (the browser_report fixture's name)
    version: str  # the browser's own name and version, as its protocol reports them

    def evaluate(self, expression: str):
        """The JSON value of a JavaScript expression in the page (promises awaited)."""

    def console_problems(self) -> list[str]:
        """Console errors and uncaught exceptions seen since the page started loading."""

    def screenshot(self) -> bytes:
        """A PNG of the whole document (not only the viewport) at device scale 1."""


def report_for_browser(demo_run: Path, out: Path) -> Path:
    """The demo recording's full report (figures included) written into ``out``; returns report.html."""
    from xsarm_twist.analysis.analyze import complete_analysis, summarize_recording
    from xsarm_twist.analysis.recording import read_recording
    from xsarm_twist.analysis.report import write_report

    rec = read_recording(demo_run / "run.mcap")
    demo = json.loads((demo_run / "summary.json").read_text())
    analysis = summarize_recording(rec, estimator=demo["estimator"], qdot_source=demo["qdot_source"],
                                   profile=demo["profile"])
    return write_report(complete_analysis(analysis, out_dir=out), out)


def find_browser(names: tuple[str, ...], package: str) -> str:
    """The first of ``names`` on PATH; the test is skipped, naming the Debian package, if none is."""
    import pytest

    for name in names:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip(f"no {names[0]} binary on PATH (looked for {', '.join(names)}); "
                f"Debian: apt-get install -y {package} (.ci/run does)")


def fresh_profile(prefix: str) -> Path:
    """An empty browser profile directory under the system temp dir (removed by :func:`stop_browser`)."""
    return Path(tempfile.mkdtemp(prefix=prefix))


def stop_browser(proc: subprocess.Popen, profile: Path) -> None:
    """End a browser started with ``start_new_session=True``: its process group (the browser and its
    content/renderer children, all started by us) by the leader's pid, then remove its profile."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=10)
    # children of the group may still be closing files in the profile; SIGKILL what is left of it
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    shutil.rmtree(profile, ignore_errors=True)


MATH_BOXES_JS = """
  [...document.querySelectorAll('math')].map(m => { const r = m.getBoundingClientRect();
    return [r.width, r.height, m.closest('div,td,p')?.previousElementSibling?.textContent || ''] })"""

FENCES_JS = """
  [...document.querySelectorAll('mtable')].map(t => {
    const prev = t.previousElementSibling, next = t.nextElementSibling;
    const h = t.getBoundingClientRect().height;
    const line = parseFloat(getComputedStyle(t).fontSize);
    return [prev ? prev.getBoundingClientRect().height : 0, next ? next.getBoundingClientRect().height : 0,
            h, line];
  })"""

ACCENTS_JS = """
  [...document.querySelectorAll('mover[accent="true"]')].map(m => {
    const [base, acc] = m.children; const b = base.getBoundingClientRect(), a = acc.getBoundingClientRect();
    const o = m.getBoundingClientRect();
    return [acc.textContent + ' on ' + base.textContent, a.bottom <= b.top + 0.35 * b.height,
            a.left + a.width / 2 >= b.left - 1, a.left + a.width / 2 <= b.right + 1, a.width > 0 && a.height > 0,
            o.height > b.height + 0.5];
  })"""

EQ_OVERFLOW_JS = """
  [...document.querySelectorAll('.eq')].filter(e => e.scrollHeight > e.clientHeight + 1)
    .map(e => e.previousElementSibling?.previousElementSibling?.textContent)"""

EQ_OVERFLOW_STYLE_JS = "[...new Set([...document.querySelectorAll('.eq')].map(e => getComputedStyle(e).overflowY))]"

IMAGES_JS = """
  Promise.all([...document.images].map(async i => { try { await i.decode(); } catch (e) { return [i.alt, 0, 0,
    i.width, i.height]; } return [i.alt, i.naturalWidth, i.naturalHeight, +i.getAttribute('width'),
    +i.getAttribute('height')]; }))"""

HEADINGS_JS = "[...document.querySelectorAll('h3')].map(h => h.textContent)"

# The text a reader sees outside <math> and <code> (names such as log_midpoint or /px100/joint_states are
# code or words, not maths): no "J_s" (a single letter, then "_"), and no combining accent, which a
# browser may draw beside its letter or not at all (the dots of 𝒱̈ on U+1D4B1 showed in neither)
PROSE_PROBLEMS_JS = r"""
  (() => { const out = [];
    const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT, { acceptNode: n =>
      n.parentElement.closest('math, code, script, style') ? NodeFilter.FILTER_REJECT : NodeFilter.FILTER_ACCEPT });
    const sub = /(?<![\p{L}\p{N}_])\p{L}\p{M}*\p{N}*_[\p{L}\p{N}]/u, mark = /\p{M}/u;
    for (let n; (n = walker.nextNode());) {
      const t = n.textContent;
      if (sub.test(t) || mark.test(t)) out.push(t.trim().slice(0, 120));
    }
    for (const m of document.querySelectorAll('math mi, math mn'))  // an mtext may name a frame
      if (m.textContent.includes('_')) out.push('maths: ' + m.textContent);
    return out; })()"""

# Every fence of a line's height: the gap between its glyph (the text's own box, not the operator's,
# which holds its spacing) and what it encloses, in em of its font: [equation, gap, side]
FENCE_GAPS_JS = """
  [...document.querySelectorAll('math mo')].filter(o => ['(', '[', ')', ']'].includes(o.textContent.trim()))
    .flatMap(o => { const f = parseFloat(getComputedStyle(o).fontSize), r = o.getBoundingClientRect();
      if (r.height > 1.6 * f) return [];  // stretched around a table or a fraction
      const range = document.createRange(); range.selectNodeContents(o); const g = range.getBoundingClientRect();
      const opening = '(['.includes(o.textContent.trim());
      const next = opening ? o.nextElementSibling : o.previousElementSibling;
      if (!next || g.width === 0) return [];
      const n = next.getBoundingClientRect();
      if (n.width === 0) return [];
      const gap = opening ? n.left - g.right : g.left - n.right;
      return [[o.closest('math').textContent.slice(0, 40), gap / f, opening ? 'after (' : 'before )']]; })"""

# The smallest script of each display equation, as a fraction of its equation's font size
SCRIPT_SIZES_JS = """
  [...document.querySelectorAll('math[display="block"]')].map(m => { const base = parseFloat(getComputedStyle(m).fontSize);
    const sizes = [...m.querySelectorAll('mi, mn, mo, mtext')].map(t => parseFloat(getComputedStyle(t).fontSize));
    return [m.closest('div')?.previousElementSibling?.previousElementSibling?.textContent || '',
            Math.min(...sizes) / base]; })"""


class ReportInBrowser:
    """The checks; a browser's module subclasses this as ``Test<Browser>`` and defines the ``page`` fixture."""

    def test_no_console_errors_or_exceptions(self, page: Page):
        page.evaluate(LATE_MESSAGES_JS)  # late messages, if any
        assert page.console_problems() == []

    def test_every_math_element_has_a_box(self, page: Page):
        boxes = page.evaluate(MATH_BOXES_JS)
        assert len(boxes) >= 15
        empty = [b for b in boxes if not (b[0] > 0 and b[1] > 0)]
        assert empty == []

    def test_fences_stretch_to_their_matrix(self, page: Page):
        # a bracket beside a table must be about as tall as the table, and far taller than one line
        fences = page.evaluate(FENCES_JS)
        assert len(fences) >= 6
        matrices = [f for f in fences if f[2] > 2.5 * f[3]]  # tables of several rows
        assert len(matrices) >= 4  # R(x,y,z,w), T, T⁻¹, M, Ad_T, J_s(q)
        short = [f for f in matrices if not (f[0] > 0.8 * f[2] and f[1] > 0.8 * f[2] and f[0] > 2 * f[3])]
        assert short == []  # each as [left, right, table height, font size] in CSS px

    def test_accents_sit_on_their_base(self, page: Page):
        # the dot of q̇, Ṫ, Ṙ, ṗ and the hat of 𝒱̂: an accent box above its base, horizontally within it
        accents = page.evaluate(ACCENTS_JS)
        assert len(accents) >= 10
        bad = [a for a in accents if not all(a[1:])]
        assert bad == []  # [what, above, not left of, not right of, has a box, mover taller than base]

    def test_no_equation_needs_a_vertical_scrollbar(self, page: Page):
        assert page.evaluate(EQ_OVERFLOW_JS) == []
        assert page.evaluate(EQ_OVERFLOW_STYLE_JS) == ["hidden"]

    def test_images_decode_to_their_stated_size(self, page: Page):
        imgs = page.evaluate(IMAGES_JS)
        assert len(imgs) >= 5
        for alt, nw, nh, w, h in imgs:
            assert nw > 0 and (nw, nh) == (w, h), alt
            assert "<" not in alt and "&" not in alt  # alt text is plain text, not escaped markup

    def test_prose_has_no_ascii_subscripts_or_loose_accents(self, page: Page):
        # "J_s(q) q̇", "T_world_ee", "𝒱_s", "|e_ω|" once stood in the text; now they are MathML
        assert page.evaluate(PROSE_PROBLEMS_JS) == []

    def test_the_second_derivative_shows_its_two_dots(self, page: Page):
        # "error ≈ Δt²|𝒱̈|/24": the diaeresis as a MathML accent, checked for its place like every accent
        accents = page.evaluate(ACCENTS_JS)
        ddot = [a for a in accents if a[0].startswith("\u00a8 on ")]
        assert ddot and all(all(a[1:]) for a in ddot), ddot

    def test_fences_sit_tight_on_their_content(self, page: Page):
        # Chromium once put a gap inside "2 ( xy − zw )" that Firefox did not: no more than a tenth of an em
        gaps = page.evaluate(FENCE_GAPS_JS)
        assert len(gaps) >= 30
        loose = [g for g in gaps if g[1] > 0.1]
        assert loose == []  # [equation, gap in em, side]

    def test_no_third_level_scripts(self, page: Page):
        # a script of a script of a script (the Space Jacobian's Ad subscript once) is under half the text's size
        sizes = page.evaluate(SCRIPT_SIZES_JS)
        assert len(sizes) >= 10
        small = [s for s in sizes if s[1] < 0.5]
        assert small == []  # [heading, smallest font size / equation's]

    def test_method_headings_are_distinct(self, page: Page):
        heads = page.evaluate(HEADINGS_JS)
        assert len(heads) == len(set(heads)), sorted(h for h in heads if heads.count(h) > 1)

    def test_screenshot_is_kept(self, page: Page, record_property):
        data = page.screenshot()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        path = ARTIFACTS / (f"report-{page.browser}.png" if page.report == "handout" else
                            f"report-{page.browser}-{page.report}.png")
        path.write_bytes(data)
        record_property("screenshot", str(path))
        record_property("browser", page.version)
        print(f"\nscreenshot of the report in headless {page.version}: {path}")
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")  # PNG's IHDR
        page_w, page_h = page.evaluate(PAGE_SIZE_JS)
        assert (width, height) == (page_w, page_h), ((width, height), (page_w, page_h))  # the whole page
