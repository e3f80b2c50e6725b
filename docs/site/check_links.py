"""Check the internal links of the built site: every relative ``href``/``src`` of every page.

Usage::

    python docs/site/check_links.py docs/site/_build/html

A relative link must name a file of the build, and a ``#fragment`` an ``id`` (or ``name``) in
that file. External links (``http:``, ``mailto:`` ...) are not fetched: CI has no network for
them. Exits 1 listing every broken link, else prints how many links it checked.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    """The link targets and anchor ids of one HTML page."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name in ("id", "name"):
                self.ids.add(value)
            elif name in ("href", "src") and not (tag == "a" and name == "src"):
                self.links.append(value)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def broken_links(site: Path) -> tuple[int, list[str]]:
    """(links checked, descriptions of the broken ones) for every ``.html`` file under ``site``."""
    pages: dict[Path, _Page] = {p.resolve(): _parse(p) for p in sorted(site.rglob("*.html"))}
    checked = 0
    broken = []
    for path, page in pages.items():
        for link in page.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith("//"):
                continue  # external
            checked += 1
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            where = f"{path.relative_to(site.resolve())}: {link}"
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{where} (no file {target})")
                continue
            if parts.fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(parts.fragment) not in ids:
                    broken.append(f"{where} (no id {parts.fragment!r} in {target.name})")
    return checked, broken


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not Path(args[0]).is_dir():
        print("usage: python docs/site/check_links.py BUILT_HTML_DIR", file=sys.stderr)
        return 2
    checked, broken = broken_links(Path(args[0]))
    if checked == 0:
        print("no internal links found: is this a built site?", file=sys.stderr)
        return 1
    for line in broken:
        print(f"broken link: {line}", file=sys.stderr)
    print(f"{checked} internal links checked, {len(broken)} broken")
    return 1 if broken else 0


if __name__ == "__main__":
    raise SystemExit(main())
