"""A real headless Chromium (Debian's package) driven by Playwright, and the app on a free local port.

Shared by the browser tests and by ``benchmarks/bench_app.py`` / the screenshots of the README.
"""

from __future__ import annotations

import os
import socket
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

CHROMIUM = os.environ.get("STICKSLIP_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def browser_missing() -> str | None:
    """Why the browser tests cannot run here (None when they can)."""
    try:
        import playwright  # noqa: F401
    except ImportError:
        return "the Python package 'playwright' is not installed (pip install -e '.[dev]')"
    if not Path(CHROMIUM).exists():
        return f"no Chromium at {CHROMIUM} (apt-get install -y chromium)"
    return None


def free_port() -> int:
    """A TCP port on 127.0.0.1 nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def running_app(scenario=None, units: str | None = None):
    """The app served by werkzeug in a thread of this process; yields its URL."""
    import logging

    from werkzeug.serving import make_server

    from stickslip.app.context import AppContext
    from stickslip.app.server import create_app

    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    app = create_app(AppContext.from_path(scenario, units))
    port = free_port()
    server = make_server("127.0.0.1", port, app.server, threaded=True)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{port}/"
    finally:
        server.shutdown()
        thread.join(timeout=10)


@contextmanager
def chromium_page(width: int = 1500, height: int = 1100):
    """A page of a fresh headless Chromium (own user-data dir; downloads accepted)."""
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="stickslip-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True, accept_downloads=True,
            viewport={"width": width, "height": height})
        try:
            page = context.pages[0] if context.pages else context.new_page()
            yield page
        finally:
            context.close()


def wait_status(page, text: str, timeout: float = 240.0) -> None:
    """Wait until the Explore status line contains ``text``."""
    page.wait_for_function("t => (document.getElementById('run-status')||{}).textContent?.includes(t)",
                           arg=text, timeout=timeout * 1e3)


def set_field(page, field_id: str, value: str) -> None:
    """Type a value into a form field and commit it (Enter for inputs, blur for text areas)."""
    box = page.locator(f"#{field_id}")
    box.fill(value)
    if box.evaluate("e => e.tagName") == "INPUT":
        box.press("Enter")
    else:
        box.blur()


def metric(page, side: str, key: str) -> float:
    """The SI value behind a metrics-table cell."""
    return float(page.locator(f"#m-{side}-{key}").get_attribute("data-si"))


def trace(page, graph_id: str, index: int, timeout: float = 60.0) -> dict:
    """``{"x": [...], "y": [...], "name": ...}`` of a trace as plotly.js holds it in the page (decoded).

    Waits until plotly.js holds the trace: while ``Plotly.react`` redraws a figure (its new data already
    set, the metrics table of the same callback already shown) ``_fullData`` is briefly null.
    """
    page.wait_for_function(
        """([id, i]) => { const g = document.querySelector('#' + id + ' .js-plotly-plot');
             return !!(g && g._fullData && g._fullData.length > i && g._fullData[i].x); }""",
        arg=[graph_id, index], timeout=timeout * 1e3)
    return page.evaluate(
        """([id, i]) => { const g = document.querySelector('#' + id + ' .js-plotly-plot');
             const tr = g._fullData[i]; return {name: tr.name, x: Array.from(tr.x), y: Array.from(tr.y)}; }""",
        [graph_id, index])


def wait_for_change(page, selector: str, attribute: str, old: str | None, timeout: float = 120.0) -> str:
    """Wait until an attribute of an element differs from ``old``; its new value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = page.locator(selector).get_attribute(attribute)
        if value is not None and value != old:
            return value
        time.sleep(0.02)
    raise TimeoutError(f"{selector}[{attribute}] stayed {old!r}")


def choose(page, dropdown_id: str, label: str) -> None:
    """Pick an option of a dcc.Dropdown by its label."""
    page.locator(f"#{dropdown_id}").click()
    page.get_by_role("option", name=label, exact=True).click()


def open_tab(page, label: str) -> None:
    """Switch to a tab of the app."""
    page.get_by_text(label, exact=True).first.click()


def click_map_cell(page, panel: int, x: float, y: float) -> None:
    """Click the map cell at display coordinates (x, y) of a panel (0 = first)."""
    pos = page.evaluate(
        """([p, x, y]) => { const g = document.querySelector('#map-graph .js-plotly-plot');
             const L = g._fullLayout; const xa = L['xaxis' + (p ? p + 1 : '')], ya = L['yaxis' + (p ? p + 1 : '')];
             const r = g.getBoundingClientRect();
             return [r.left + xa._offset + xa.l2p(x), r.top + ya._offset + ya.l2p(y)]; }""",
        [panel, x, y])
    page.mouse.click(pos[0], pos[1])


def heatmap_z(page, index: int) -> list[list[float]]:
    """The z grid of a heat map of the Map view, rows = y values (decoded by plotly.js)."""
    return page.evaluate(
        """i => { const g = document.querySelector('#map-graph .js-plotly-plot');
             return Array.from(g._fullData[i].z, row => Array.from(row, v => (v === null ? NaN : v))); }""",
        index)


ROOT = Path(__file__).resolve().parents[2]
EXAMPLE_LOG = ROOT / "examples" / "logs" / "rig.las"


def run_map(page, nx: int = 21, ny: int = 21, timeout: float = 120.0) -> float:
    """Run a map from the Map tab; seconds from the click to the drawn map, measured in the page."""
    open_tab(page, "Map")
    page.locator("#map-nx").fill(str(nx))
    page.locator("#map-ny").fill(str(ny))
    old = page.locator("#map-status").text_content()
    page.evaluate("() => { window.__t0 = performance.now(); }")
    page.locator("#map-run").click()
    page.wait_for_function(
        """old => { const s = document.getElementById('map-status');
                   const g = document.querySelector('#map-graph .js-plotly-plot');
                   if (s && s.textContent.includes('runs in') && s.textContent !== old && g && g._fullData &&
                       g._fullData.length && g._fullData[0].type === 'heatmap') {
                     window.__t1 = performance.now(); return true; }
                   return false; }""", arg=old, timeout=timeout * 1e3)
    return page.evaluate("() => (window.__t1 - window.__t0) / 1e3")


def timed_field_change(page, field_id: str, value: str, timeout: float = 30.0) -> float:
    """Seconds from committing a field (Enter) to new metrics and a redrawn bit-speed plot, in the page."""
    old = page.evaluate(
        """() => { const g = document.querySelector('#graph-a .js-plotly-plot');
                   return [document.getElementById('m-a-startup_stick_s').getAttribute('data-si'),
                           Array.from(g._fullData[1].y.slice(0, 400)).join(',')]; }""")
    box = page.locator(f"#{field_id}")
    box.fill(value)
    page.evaluate("() => { window.__t0 = performance.now(); }")
    box.press("Enter")
    page.wait_for_function(
        """old => { const g = document.querySelector('#graph-a .js-plotly-plot');
                    const m = document.getElementById('m-a-startup_stick_s').getAttribute('data-si');
                    const y = Array.from(g._fullData[1].y.slice(0, 400)).join(',');
                    if (m !== old[0] && y !== old[1]) { window.__t1 = performance.now(); return true; }
                    return false; }""", arg=old, timeout=timeout * 1e3)
    return page.evaluate("() => (window.__t1 - window.__t0) / 1e3")


def take_screenshots(page, url: str, out_dir: Path) -> list[Path]:
    """The three views as PNG: Explore (paper's loop vs stiff PI), a 21 × 21 map, the example log."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    page.goto(url)
    wait_status(page, "simulated")
    shots = [out_dir / "app-explore.png", out_dir / "app-map.png", out_dir / "app-log.png"]
    page.screenshot(path=str(shots[0]), full_page=True)
    run_map(page)
    page.screenshot(path=str(shots[1]), full_page=True)
    open_tab(page, "Log")
    page.locator("#log-upload input[type=file]").set_input_files(str(EXAMPLE_LOG))
    page.wait_for_selector("#log-rms-dev", timeout=180e3)
    page.wait_for_timeout(500)
    page.screenshot(path=str(shots[2]), full_page=True)
    return shots


if __name__ == "__main__":  # python tests/app/browser.py docs/figures
    import sys

    with running_app() as address, chromium_page(1400, 1000) as p:
        for shot in take_screenshots(p, address, Path(sys.argv[1] if len(sys.argv) > 1 else "docs/figures")):
            print(shot)
