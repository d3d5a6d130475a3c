"""The front page and docs/: every relative link resolves, and the text cites no provenance.

A link resolves when its file exists and, for ``page.md#anchor``, the page has a heading whose
GitHub anchor is ``anchor``. Links to other sites are not fetched.
"""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pytest


def _root() -> Path:
    """The checkout: the first folder above this file holding pyproject.toml."""
    for folder in Path(__file__).resolve().parents:
        if (folder / "pyproject.toml").is_file():
            return folder
    raise FileNotFoundError("no pyproject.toml above tests/")


ROOT = _root()
PAGES = sorted(
    [ROOT / "README.md", ROOT / "benchmarks" / "README.md", *(ROOT / "docs").glob("*.md")]
)
# Generated from the configuration code by its own command (and checked by its own test).
KEY_TABLE = ROOT / "docs" / "keys.md"

FENCE = re.compile(r"^(```|~~~)")
CODE_SPAN = re.compile(r"`[^`]*`")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)  # http:, https:, mailto:


def prose_lines(text: str, blank_code: bool = True) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks, inline code spans blanked if asked."""
    out, fenced = [], False
    for number, line in enumerate(text.splitlines(), start=1):
        if FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            out.append((number, CODE_SPAN.sub("``", line) if blank_code else line))
    return out


def links(page: Path) -> list[tuple[int, str]]:
    """(line number, target) of every inline link and image of ``page``."""
    lines = prose_lines(page.read_text())
    return [(n, m.group(1)) for n, line in lines for m in LINK.finditer(line)]


def github_anchor(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, each space a hyphen."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link keeps its text
    text = text.replace("\\", "").lower()
    kept = "".join(
        c
        for c in text
        if c in " -_" or unicodedata.category(c)[0] in "LN"  # letters, numbers
    )
    return kept.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every heading anchor of ``page``, duplicates numbered as GitHub does (-1, -2, …)."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(page.read_text(), blank_code=False):
        match = HEADING.match(line)
        if not match:
            continue
        anchor = github_anchor(match.group(2).replace("`", ""))
        count = seen.get(anchor, 0)
        seen[anchor] = count + 1
        out.add(anchor if count == 0 else f"{anchor}-{count}")
    return out


def broken_links(page: Path, root: Path = ROOT) -> list[str]:
    """One message per link of ``page`` that does not resolve (paths shown from ``root``)."""
    broken = []
    for number, target in links(page):
        if EXTERNAL.match(target):
            continue
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        where = f"{page.relative_to(root)}:{number}: {target}"
        if resolved == KEY_TABLE and not KEY_TABLE.exists():
            continue  # test_key_table_is_present reports it
        if not resolved.exists():
            broken.append(f"{where}: no file {resolved}")
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
            broken.append(f"{where}: no heading with anchor #{anchor} in {resolved.name}")
    return broken


def test_the_checker_sees_files_and_anchors(tmp_path: Path) -> None:
    # The checker itself: a missing file, a missing anchor, and links in code are not links.
    (tmp_path / "b.md").write_text("# Data flow: loop → wind\n## u\\* against `cells`\n")
    page = tmp_path / "a.md"
    page.write_text(
        "[ok](b.md#data-flow-loop--wind) [ok](b.md#u-against-cells) [ok](#top)\n"
        "# Top\n[gone](c.md) [bad](b.md#nowhere) `[code](d.md)`\n```\n[fenced](e.md)\n```\n"
    )
    assert github_anchor("Packing squeezed rests (not in the thesis)") == (
        "packing-squeezed-rests-not-in-the-thesis"
    )
    found = [b.split(": ", 1)[1].split(":")[0] for b in broken_links(page, root=tmp_path)]
    assert found == ["c.md", "b.md#nowhere"]


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_relative_links_resolve(page: Path) -> None:
    assert links(page) or page.name == "README.md", f"{page}: no links at all"
    assert broken_links(page) == []


def test_key_table_is_present() -> None:
    if not KEY_TABLE.exists():
        pytest.skip(f"{KEY_TABLE.relative_to(ROOT)} is generated from the configuration code")
    assert KEY_TABLE.read_text().strip(), f"{KEY_TABLE} is empty"


PROVENANCE = [
    (re.compile(r"issue ?#?[0-9]|session [0-9]", re.IGNORECASE), "a tracker number or session"),
    # A commit hash: 7 to 40 hex digits with at least one digit and one letter.
    (re.compile(r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b"), "a commit hash"),
    (re.compile(r"DESIGN\.md"), "a file outside the repository"),
]


TEXTS = [*PAGES, ROOT / "CITATION.cff"]


@pytest.mark.parametrize("page", TEXTS, ids=[str(p.relative_to(ROOT)) for p in TEXTS])
def test_no_provenance_labels(page: Path) -> None:
    # Say what the text means, not which tracker entry, session or commit it came from.
    found = [
        f"{page.relative_to(ROOT)}:{n}: {what}: {m.group(0)!r}"
        for n, line in enumerate(page.read_text().splitlines(), start=1)
        for pattern, what in PROVENANCE
        for m in pattern.finditer(line)
    ]
    assert found == []


def test_front_page_is_short() -> None:
    lines = (ROOT / "README.md").read_text().count("\n")
    assert lines < 150, f"README.md has {lines} lines: move detail into docs/"
