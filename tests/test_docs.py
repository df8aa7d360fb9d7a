"""The documentation in docs/: code cites its pages, the pages exist and their links resolve."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CODE_DIRS = ("src", "tests", "benchmarks")
STALE_WORD = "NOTE" + "S"
"""The name of a notes file that is not in the repository (spelled in two parts so that this file
does not contain it)."""
DOC_PATH = re.compile(r"docs/[\w./-]+?\.md")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _code_files() -> list[Path]:
    """Every text file under src/, tests/ and benchmarks/ (caches left out)."""
    out = []
    for name in CODE_DIRS:
        for path in sorted((ROOT / name).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                out.append(path)
    return out


def _read(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def _pages() -> list[Path]:
    return sorted(DOCS.glob("*.md"))


def _outside_code(text: str) -> list[str]:
    """The lines of a Markdown text outside fenced code blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Anchors of every heading of a page (repeated headings get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    for line in _outside_code(_read(page)):
        m = re.match(r"#{1,6}\s+(.*)", line)
        if not m:
            continue
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def relative_links(page: Path) -> list[str]:
    """Link targets of a page that are not URLs (relative paths and #anchors)."""
    targets = []
    for line in _outside_code(_read(page)):
        for target in LINK.findall(line):
            if not re.match(r"[a-z]+:", target):
                targets.append(target)
    return targets


def test_slug_follows_github() -> None:
    assert slug("Integration: RK4 and its step") == "integration-rk4-and-its-step"
    assert slug("Kinematics (Eqs. 2–4)") == "kinematics-eqs-24"
    assert slug("The 0.36 m corner error") == "the-036-m-corner-error"


def test_no_file_cites_the_missing_notes() -> None:
    word = re.compile(rf"\b{STALE_WORD}\b")
    files = _code_files()
    assert len(files) > 10
    offenders = [str(p.relative_to(ROOT)) for p in files if word.search(_read(p))]
    assert offenders == []


def test_every_docs_page_named_in_the_code_exists() -> None:
    cited = {m for p in _code_files() for m in DOC_PATH.findall(_read(p))}
    assert cited, "the code cites no docs page"
    missing = sorted(c for c in cited if not (ROOT / c).is_file())
    assert missing == []


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_relative_links_resolve(page: Path) -> None:
    broken = []
    for target in relative_links(page):
        path, _, anchor = target.partition("#")
        dest = page if path == "" else (page.parent / path)
        missing_anchor = dest.is_file() and bool(anchor) and anchor not in anchors(dest)
        if not dest.is_file() or missing_anchor:
            broken.append(target)
    assert broken == []


def test_index_links_every_page() -> None:
    index = DOCS / "README.md"
    linked = {t.partition("#")[0] for t in relative_links(index)}
    pages = {p.name for p in _pages()} - {"README.md"}
    assert len(pages) >= 8
    assert pages - linked == set()
