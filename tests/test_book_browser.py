"""The built book in headless Chromium: every page loads offline, its equations typeset, its
figures show.

Builds the HTML from the committed notebooks first (as ``rotortfe book --no-execute`` does)
when ``_build/html`` is missing or older than its sources; needs Debian's ``chromium``
(installed by ``.ci/run``).  Each page is served from
a local HTTP server that records every request, opened with Chromium's own ``--dump-dom``
switch (the DOM after the scripts ran, MathJax included), with every host but the local one
unresolvable, as on a machine without network.  Screenshots of two pages go to
``_build/screenshots/``.
"""

import functools
import os
import http.server
import re
import shutil
import subprocess
import threading
from pathlib import Path
from urllib.parse import unquote, urljoin, urlparse

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
HTML = ROOT / "_build" / "html"
SHOTS = ROOT / "_build" / "screenshots"
SCREENSHOT_PAGES = ("book/convergence.html", "book/flapping_stability.html")



def _newest_source_mtime():
    sources = [ROOT / "_config.yml", ROOT / "_toc.yml", *(ROOT / "book").rglob("*"), *(ROOT / "src").rglob("*.py")]
    return max(p.stat().st_mtime for p in sources if p.is_file() and "results" not in p.parts)


def _ensure_built():
    """Build the HTML from the committed notebooks when it is missing or older than its sources.

    The build is ``jupyter-book build . -W -n --keep-going`` (warnings are errors), so a
    docstring or page that warns fails here, as it would fail ``rotortfe book``.
    """
    index = HTML / "index.html"
    if index.is_file() and index.stat().st_mtime >= _newest_source_mtime():
        return
    from rotortfe.cli import build_book

    code = build_book(ROOT)
    if code != 0 or not index.is_file():
        pytest.fail(f"`jupyter-book build . -W -n --keep-going` failed with exit code {code}", pytrace=False)


_ensure_built()

pytestmark = pytest.mark.browser


def _pages():
    skip = ("_sources", "_static", "_images")
    return sorted(
        p.relative_to(HTML).as_posix()
        for p in HTML.rglob("*.html")
        if not p.relative_to(HTML).parts[0] in skip
    )


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    message = "headless Chromium is needed for the book test: `apt-get install -y chromium` (see .ci/run)"
    if os.environ.get("CI"):
        pytest.fail(message)  # CI installs it: a missing browser there is a broken setup, not a skip
    pytest.skip(message)


#: A page that shows ``/<page>`` in an iframe ``<width>`` CSS pixels wide and writes, into its
#: own <pre id="probe">, the text column's width in characters of the cells' monospace font and
#: the cell outputs that the page clips (``GET /__fit/<width>/<page>``).
FIT_PROBE = """<!DOCTYPE html><html><body>
<iframe id="page" src="/%(page)s" style="width:%(width)dpx;height:900px;border:0"></iframe>
<pre id="probe">pending</pre><script>
document.getElementById("page").onload = function () { setTimeout(function () {
  var doc = document.getElementById("page").contentDocument, lines = [], fewest = 1e9;
  doc.querySelectorAll("div.cell_output pre").forEach(function (pre) {
    var ruler = doc.createElement("span"), style = getComputedStyle(pre);
    ruler.textContent = "0".repeat(100);
    pre.appendChild(ruler);
    var room = pre.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight);
    var chars = Math.floor(100 * room / ruler.getBoundingClientRect().width);
    pre.removeChild(ruler);
    fewest = Math.min(fewest, chars);
    if (pre.scrollWidth > pre.clientWidth + 1 && !pre.closest(".tag_wide-output"))
      lines.push("clipped: " + pre.textContent.split("\\n")[0].slice(0, 70));
  });
  lines.unshift("columns " + fewest);
  document.getElementById("probe").textContent = lines.join("\\n");
}, 1000); };
</script></body></html>"""


class _RecordingHandler(http.server.SimpleHTTPRequestHandler):
    def log_request(self, code="-", size="-"):
        self.server.requests.append((unquote(urlparse(self.path).path), int(code)))

    def do_GET(self):
        if self.path.startswith(("/__fit/", "/__phone/", "/__math/")):
            kind, width, page = self.path[len("/__"):].split("/", 2)
            probe = {"fit": FIT_PROBE, "phone": PHONE_PROBE, "math": MATH_PROBE}[kind]
            body = (probe % {"page": page, "width": int(width)}).encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)
            return
        super().do_GET()

    def log_message(self, *args):  # quiet
        pass


@pytest.fixture()
def server():
    handler = functools.partial(_RecordingHandler, directory=str(HTML))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    httpd.requests = []
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield httpd
    httpd.shutdown()
    httpd.server_close()


def _browse(url, tmp_path, *extra):
    cmd = [
        _chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
        "--no-first-run", "--disable-extensions", "--hide-scrollbars",
        f"--user-data-dir={tmp_path / 'profile'}",
        # offline: no host but the local server resolves
        "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
        "--enable-logging=stderr", "--v=0", "--virtual-time-budget=8000",
        *extra, url,
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    return done.stdout, done.stderr


# Chromium logs every console message at INFO, console.error too: the words of an error decide
# (the theme's "Got invalid theme mode" on a first visit went unseen with only Uncaught/Failed)
CONSOLE_ERROR = re.compile(r'CONSOLE[^\]]*\] "([^"]*\b(?:Uncaught|Failed|[Ee]rror|[Ii]nvalid|[Cc]annot|undefined)\b[^"]*)"')
EXTERNAL = re.compile(r'<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)="((?:https?:)?//[^"]*)"', re.I)
STATIC_MATH = re.compile(r'<(?:div|span) class="math[ "]')
IMG = re.compile(r'<img\b[^>]*\bsrc="([^"]+)"', re.I)
IMG_TAG = re.compile(r'<img\b[^>]*>', re.I)


def _attribute(tag, name):
    found = re.search(rf'\b{name}="([^"]*)"', tag)
    return None if found is None else found.group(1)


@pytest.mark.parametrize("page", _pages())
def test_page_loads_offline_with_math_and_figures(page, server, tmp_path):
    base = f"http://127.0.0.1:{server.server_port}/"
    url = urljoin(base, page)
    dom, log = _browse(url, tmp_path, "--dump-dom")
    assert "</html>" in dom.lower(), f"{page}: Chromium returned no DOM; its log:\n{log[-2000:]}"

    failed = [(path, code) for path, code in server.requests if code >= 400]
    assert not failed, f"{page}: failed resource loads (path, HTTP status): {failed}"
    console = [m.group(1) for m in CONSOLE_ERROR.finditer(log)]
    assert not console, f"{page}: browser console errors: {console}"
    external = EXTERNAL.findall(dom)
    assert not external, f"{page}: resources from outside the book (unavailable offline): {external}"

    static = (HTML / page).read_text(encoding="utf-8")
    n_math = len(STATIC_MATH.findall(static))
    n_typeset = dom.count("<mjx-container")
    assert n_typeset >= n_math, f"{page}: {n_math} math elements but only {n_typeset} typeset by MathJax"
    assert "<mjx-merror" not in dom, f"{page}: MathJax reports a TeX error"

    served = {path for path, code in server.requests if code == 200}
    for src in IMG.findall(static):
        if src.startswith("data:"):
            continue
        path = urlparse(urljoin(url, src)).path
        file = HTML / unquote(path).lstrip("/")
        assert file.is_file() and file.stat().st_size > 0, f"{page}: figure {src} missing or empty"
        assert unquote(path) in served, f"{page}: the browser did not load the figure {src}"
        assert f'src="{src}"' in dom, f"{page}: figure {src} is not in the rendered page"
        if file.suffix.lower() == ".png":
            import matplotlib.image

            pixels = matplotlib.image.imread(file)
            assert min(pixels.shape[:2]) > 10 and float(np.std(pixels)) > 0.0, f"{page}: figure {src} is blank"
    for tag in IMG_TAG.findall(static):
        src, alt = _attribute(tag, "src"), _attribute(tag, "alt")
        if "_images/" not in src:
            continue  # (the theme's icons, e.g. the module index's "-" toggle)
        # (myst-nb's default alt is the image's own path: a screen reader read out a hash)
        assert alt and len(alt) >= 40 and "_images/" not in alt and not alt.endswith(".png"), (
            f"{page}: figure {src} has no description (alt={alt!r}): set the cell's metadata mystnb.image.alt")
        if src.endswith(".png"):
            import matplotlib.image

            # retina: twice the pixels of the size shown, sharp on a high-resolution screen and under
            # a phone's zoom (they were shown 1:1, at 90 dpi)
            shown = re.search(r"width:\s*([\d.]+)px", _attribute(tag, "style") or "")  # (myst-nb's, from the output)
            pixels = matplotlib.image.imread(HTML / unquote(urlparse(urljoin(url, src)).path).lstrip("/")).shape[1]
            assert shown and pixels >= 1.9 * float(shown.group(1)), (
                f"{page}: figure {src} is {pixels} px wide shown at {shown and shown.group(0)}: not a retina image")


def _toc_pages():
    return {p for p in _pages() if p.startswith("book/")}


def test_every_toc_chapter_was_built():
    toc = (ROOT / "_toc.yml").read_text()
    files = re.findall(r"file:\s*(\S+)", toc) + re.findall(r"root:\s*(\S+)", toc)
    missing = [f for f in files if f"{f}.html" not in _toc_pages()]
    assert not missing, f"chapters of _toc.yml without an HTML page: {missing}"


@pytest.mark.parametrize("page", SCREENSHOT_PAGES)
def test_screenshot(page, server, tmp_path):
    SHOTS.mkdir(parents=True, exist_ok=True)
    target = SHOTS / (Path(page).stem + ".png")
    target.unlink(missing_ok=True)
    url = urljoin(f"http://127.0.0.1:{server.server_port}/", page)
    _, log = _browse(url, tmp_path, f"--screenshot={target}", "--window-size=1280,1800")
    assert target.is_file() and target.stat().st_size > 10_000, f"no screenshot of {page}; log:\n{log[-2000:]}"
    import matplotlib.image

    pixels = matplotlib.image.imread(target)
    assert float(np.std(pixels)) > 0.01, f"the screenshot of {page} is blank"


def test_the_html_options_of_config_reach_the_pages():
    # sphinx.config.html_theme_options replaces the dict jupyter-book builds from `html:`, which
    # silently dropped the footer text and the intro's entry in the navigation
    page = (HTML / "book" / "convergence.html").read_text()
    assert "Rendered from the notebooks executed by papermill" in page
    chapters = re.findall(r'<li class="toctree-l1[^>]*>\s*<a[^>]*href="([^"]+)"', page)
    assert chapters and chapters[0] == "intro.html", chapters[:3]  # the intro heads the chapter list


def test_the_landing_page_has_the_book_title_and_a_link_to_the_intro():
    # jupyter-book's own index.html was one meta-refresh line: no <title>, nothing to click
    import yaml

    title = yaml.safe_load((ROOT / "_config.yml").read_text())["title"]
    page = (HTML / "index.html").read_text(encoding="utf-8")
    assert re.search(r"<title>(.*?)</title>", page).group(1) == title
    assert 'content="0; url=book/intro.html"' in page and '<a href="book/intro.html">' in page
    assert (HTML / "book" / "intro.html").is_file()


#: A page that shows ``/<page>`` in an iframe ``<width>`` CSS pixels wide (a phone's layout: the
#: media queries see the iframe's width) and writes into its <pre id="probe"> the width the page
#: lays out at and the elements that stick out (``GET /__phone/<width>/<page>``).
PHONE_PROBE = """<!DOCTYPE html><html><body>
<iframe id="page" src="/%(page)s" style="width:%(width)dpx;height:844px;border:0"></iframe>
<pre id="probe">pending</pre><script>
document.getElementById("page").onload = function () { setTimeout(function () {
  var doc = document.getElementById("page").contentDocument, lines = [];
  lines.push("width " + doc.documentElement.scrollWidth);
  doc.querySelectorAll("article td").forEach(function (e) {
    var r = e.getBoundingClientRect();  // a table cell past the screen's edge, even in a scroll box
    if (r.right > %(width)d + 1 && (e.textContent || "").trim() && !e.closest(".cell_output"))
      lines.push("off-screen cell: " + (e.textContent || "").slice(0, 60).replace(/\\s+/g, " "));
  });
  doc.querySelectorAll("article *").forEach(function (e) {
    var r = e.getBoundingClientRect();
    if (r.right > %(width)d + 1 && r.width > 0 && !e.parentElement.closest(".pst-scrollable-table-container, pre, .cell_output, mjx-container, .highlight, .tag_wide-output, .MathJax_Display, div.math-wrapper, .math"))
      lines.push(e.tagName + "." + e.className + ": " + (e.textContent || "").slice(0, 60).replace(/\\s+/g, " "));
  });
  document.getElementById("probe").textContent = lines.slice(0, 12).join("\\n");
}, 2500); };
</script></body></html>"""
PHONE_WIDTH = 390


#: Characters of the cells' monospace font that a cell output shows without scrolling, at the
#: window width of a common laptop; the printed lines of the notebooks are kept to this
#: (tests/test_book_layout.py), and book/_static/rotortfe.css makes the room.
TEXT_COLUMNS = 100
LAPTOP_WIDTH = 1366


def _probe(server, tmp_path, kind, width, page, first):
    """The lines a probe page (FIT_PROBE, PHONE_PROBE or MATH_PROBE: ``kind`` 'fit', 'phone' or 'math')
    wrote about ``page``."""
    url = f"http://127.0.0.1:{server.server_port}/__{kind}/{width}/{page}"
    dom, log = _browse(url, tmp_path, "--dump-dom", f"--window-size={width + 60},1000")
    probe = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert probe and probe.group(1).startswith(f"{first} "), f"{page}: no measurement; log:\n{log[-2000:]}"
    return probe.group(1).split("\n")


@pytest.mark.parametrize("page", ["book/flap_lag_response.html", "book/flap_lag_stability.html",
                                  "book/convergence.html"])
def test_printed_tables_fit_the_text_column(page, server, tmp_path):
    # the theme's 14 px monospace in its text column showed 89 characters at 1366 px: the
    # trim table of the flap-lag response (113 columns) hid its harmonics behind a scroll bar
    lines = _probe(server, tmp_path, "fit", LAPTOP_WIDTH, page, "columns")
    columns = int(lines[0].split()[1])
    assert columns >= TEXT_COLUMNS, f"{page}: a cell output shows {columns} characters at {LAPTOP_WIDTH} px"
    assert len(lines) == 1, f"{page}: outputs clipped at {LAPTOP_WIDTH} px: {lines[1:]}"


@pytest.mark.parametrize("page", sorted(_toc_pages()))
def test_pages_fit_a_phone_without_panning_sideways(page, server, tmp_path):
    # unbreakable inline code (rotortfe.studies.stability_map.flapping_max_real) laid three
    # chapters out at 414-431 px on a 390 px phone, and the hidden assistive MathML of a wide
    # equation the API page at 660 px: the page could be panned into blank space
    lines = _probe(server, tmp_path, "phone", PHONE_WIDTH, page, "width")
    width = int(lines[0].split()[1])
    # (the equation index's four columns put its errata off-screen, behind an overlay scroll bar)
    off = [line for line in lines if line.startswith("off-screen cell")]
    assert not off, f"{page}: table cells past the edge of a {PHONE_WIDTH} px phone: {off}"
    assert width <= PHONE_WIDTH, f"{page}: lays out {width} px wide on a {PHONE_WIDTH} px phone; sticking out: {lines[1:]}"


#: A page that shows ``/<page>`` in an iframe ``<width>`` CSS pixels wide and, once MathJax has
#: typeset it, writes into its <pre id="probe"> the number of display equations and of those wider
#: than their box (they scroll), then one line per equation number that sits on the same line as
#: (or over) an equation that is cut, and per scrolling equation without a scroll cue
#: (``GET /__math/<width>/<page>``).
MATH_PROBE = """<!DOCTYPE html><html><body>
<iframe id="page" src="/%(page)s" style="width:%(width)dpx;height:844px;border:0"></iframe>
<pre id="probe">pending</pre><script>
document.getElementById("page").onload = function () {
  var win = document.getElementById("page").contentWindow;
  var typeset = win.MathJax && win.MathJax.startup && win.MathJax.startup.promise;
  Promise.resolve(typeset).then(function () { setTimeout(function () {
    var doc = win.document, lines = [], n = 0, wide = 0;
    doc.querySelectorAll("article mjx-container[display=true]").forEach(function (m) {
      n += 1;
      if (m.scrollWidth <= m.clientWidth + 1) return;
      wide += 1;
      if (getComputedStyle(m).backgroundImage.indexOf("gradient") < 0)
        lines.push("no scroll cue: " + (m.textContent || "").slice(0, 40));
      var box = m.closest("div.math"), tag = box && box.querySelector(":scope > span.eqno");
      if (!tag) return;
      var e = m.getBoundingClientRect(), t = tag.getBoundingClientRect();
      if (t.top < e.bottom - 1 && t.bottom > e.top + 1)  // the number beside the cut (or over it)
        lines.push("label beside a cut equation: " + tag.textContent.replace("#", "").trim()
                   + " (equation " + m.scrollWidth + " px in " + m.clientWidth + " px)");
    });
    lines.unshift("math " + n + " " + wide);
    document.getElementById("probe").textContent = lines.join("\\n");
  }, 500); });
};
</script></body></html>"""


#: The display equations of a page that may still scroll sideways on a PHONE_WIDTH phone (a page
#: not listed: none).  26 of the 72 scrolled; the long ones of the chapters' markdown now break
#: over lines (before -> now: basis_functions 1 -> 0, bilinear_formulation 5 -> 1,
#: flap_lag_derivation 8 -> 4, flap_lag_stability 1 -> 0, flapping_equation 3 -> 1,
#: imposed_periodicity 1 -> 0), and so do the API page's docstring equations (7 -> 0).  Those left
#: are sympy outputs of code cells: the stiffness-like matrix of bilinear_formulation, x1^T, 2T/I and
#: the flap and lag equations of flap_lag_derivation, F(psi) of flapping_equation.
SCROLLING_DISPLAYS = {
    "book/bilinear_formulation.html": 1,
    "book/flap_lag_derivation.html": 4,
    "book/flapping_equation.html": 1,
}


@pytest.mark.parametrize("page", sorted(_toc_pages()))
def test_display_equations_on_a_phone(page, server, tmp_path):
    # 40 of the 72 display equations scrolled on a 390 px phone, with no sign of it, and the
    # equation number beside the cut read as part of the equation: Eq. (49) showed
    # "... + [1 + γ/8 ( (49)".  The number now goes under the equation, the display math is set
    # smaller (26 still scrolled), a scrolling box shows a shadow at its hidden edge, and the long
    # equations break over lines (6 still scroll: SCROLLING_DISPLAYS).
    lines = _probe(server, tmp_path, "math", PHONE_WIDTH, page, "math")
    assert len(lines) == 1, f"{page} at {PHONE_WIDTH} px ({lines[0]}: displays, wider than their box): {lines[1:]}"
    displays, wide = map(int, lines[0].split()[1:3])
    allowed = SCROLLING_DISPLAYS.get(page, 0)
    assert wide <= allowed, (
        f"{page}: {wide} of its {displays} display equations scroll sideways on a {PHONE_WIDTH} px phone, "
        f"at most {allowed} did (SCROLLING_DISPLAYS): break the new long ones over lines")
