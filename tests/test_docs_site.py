"""The docs site as a reader sees it: every built page opened in headless Chromium.

A strict ``mkdocs build`` checks the Markdown; this checks what the browser shows. Each
page must load with no JavaScript error and no request that leaves the site (the site
serves its own mermaid), draw every mermaid diagram as an SVG that is not mermaid's
error picture, show no unresolved ``--8<--`` include and no raw reStructuredText, load
every image, and link only to pages and anchors that exist.

Chromium is Debian's (``apt-get install chromium``), driven by playwright; ``.ci/run``
installs both and sets ``LFBD_REQUIRE_BROWSER=1``, so CI fails where a local run without
Chromium skips.
"""

from __future__ import annotations

import functools
import html.parser
import http.server
import os
import re
import subprocess
import sys
import threading
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]

# One xdist worker opens the site and the reports: one Chromium for the session.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("browser")]

UNRESOLVED_INCLUDE = re.compile(r"-{1,2}\s*8\s*<\s*-{1,2}")
RST_ROLE = re.compile(
    r":(?:py:)?(?:class|func|meth|mod|attr|exc|data|obj|ref|doc|term):[`~\w]"
)
RST_DIRECTIVE = re.compile(r"^\s*\.\. [a-z][\w-]*::", re.M)


class _Ids(html.parser.HTMLParser):
    """The ``id`` (and ``name``) attributes of one HTML file: what ``#anchor`` can
    hit."""

    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for key, value in attrs:
            if key in ("id", "name") and value:
                self.ids.add(value)


@functools.cache
def _anchors(page: Path) -> frozenset[str]:
    parser = _Ids()
    parser.feed(page.read_text(encoding="utf-8"))
    return frozenset(parser.ids)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built with ``mkdocs build --strict``: here, or once by ``.ci/run``,
    which builds it first and names the folder in ``LFBD_BUILT_SITE``."""
    if built := os.environ.get("LFBD_BUILT_SITE"):
        assert (Path(built) / "index.html").is_file(), f"no site in {built}"
        return Path(built)
    folder = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--site-dir",
            str(folder),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    return folder


@pytest.fixture(scope="module")
def server(site):
    handler = functools.partial(_QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


# Material draws each diagram into a closed shadow root; opened here so the check can
# read the SVG.
_OPEN_SHADOW_ROOTS = """
const attachShadow = Element.prototype.attachShadow;
Element.prototype.attachShadow = function (init) {
  return attachShadow.call(this, { ...init, mode: "open" });
};
"""

_PAGE_FACTS = """() => {
  const main = document.querySelector("article") || document.body;
  const diagrams = [...document.querySelectorAll(".mermaid")].map((node) => {
    const svg = (node.shadowRoot || node).querySelector("svg");
    return svg ? svg.textContent : null;
  });
  const images = [...document.images].map((img) => ({
    src: img.currentSrc || img.src, ok: img.complete && img.naturalWidth > 0 }));
  const links = [...document.querySelectorAll("a[href]")].map((a) => a.href);
  return { text: main.innerText, diagrams, images, links };
}"""


def _page_defects(browser, server: str, site: Path, page: Path) -> list[str]:
    """Everything wrong with one built page as Chromium renders it."""
    defects: list[str] = []
    context = browser.new_context()
    context.add_init_script(_OPEN_SHADOW_ROOTS)
    tab = context.new_page()
    tab.on("pageerror", lambda error: defects.append(f"JavaScript error: {error}"))
    tab.on(
        "console",
        lambda message: (
            defects.append(f"console error: {message.text}")
            if message.type == "error"
            else None
        ),
    )

    def _route(route) -> None:
        if route.request.url.startswith(server):
            route.continue_()
        else:
            defects.append(f"request outside the site: {route.request.url}")
            route.abort()

    tab.route("**/*", _route)
    tab.on(
        "response",
        lambda response: (
            defects.append(f"HTTP {response.status}: {response.url}")
            if response.status >= 400
            else None
        ),
    )
    url = f"{server}/{page.relative_to(site).as_posix()}"
    tab.goto(url, wait_until="load")
    if tab.locator(".mermaid").count():
        try:
            tab.wait_for_function(
                """() => [...document.querySelectorAll(".mermaid")].every(
                       (n) => (n.shadowRoot || n).querySelector("svg"))""",
                timeout=15_000,
            )
        except Exception:
            defects.append("a mermaid diagram was not drawn within 15 s")
    facts = tab.evaluate(_PAGE_FACTS)
    context.close()

    text = facts["text"]
    if match := UNRESOLVED_INCLUDE.search(text):
        line = text[match.start() : text.find("\n", match.start())]
        defects.append(f"unresolved include on the page: {line!r}")
    for pattern, what in ((RST_ROLE, "role"), (RST_DIRECTIVE, "directive")):
        if match := pattern.search(text):
            snippet = text[max(0, match.start() - 40) : match.end() + 40]
            defects.append(f"raw reStructuredText {what}: {snippet!r}")
    for index, svg_text in enumerate(facts["diagrams"]):
        if svg_text is None:
            defects.append(f"mermaid diagram {index} is not an SVG")
        elif "Syntax error" in svg_text:
            defects.append(f"mermaid diagram {index} is mermaid's syntax-error picture")
    for image in facts["images"]:
        if not image["ok"]:
            defects.append(f"image does not load: {image['src']}")
    for link in facts["links"]:
        if problem := _link_problem(link, server, site):
            defects.append(problem)
    return defects


def _link_problem(link: str, server: str, site: Path) -> str | None:
    if not link.startswith(server):
        return None
    parts = urlsplit(link)
    target = site / unquote(parts.path).lstrip("/")
    if target.is_dir():
        target = target / "index.html"
    if not target.is_file():
        return f"link to a missing page: {link}"
    fragment = unquote(parts.fragment)
    if fragment and target.suffix == ".html" and fragment not in _anchors(target):
        return f"link to a missing anchor: {link}"
    return None


def _pages(site: Path) -> list[Path]:
    return sorted(p for p in site.rglob("*.html") if p.name != "404.html")


def test_every_page_renders_as_written(site, server, browser):
    pages = _pages(site)
    assert len(pages) > 20, "the site has fewer pages than the navigation lists"
    problems = {
        page.relative_to(site).as_posix(): found
        for page in pages
        if (found := _page_defects(browser, server, site, page))
    }
    report = "\n".join(
        f"{name}:\n  " + "\n  ".join(found) for name, found in problems.items()
    )
    assert not problems, f"pages that do not render as written:\n{report}"


def test_the_concepts_diagram_is_drawn(site, server, browser):
    """The check above looks at diagrams only where a page has one; this page must."""
    page = site / "concepts.html"
    assert "mermaid" in page.read_text(encoding="utf-8")
    assert _page_defects(browser, server, site, page) == []
