"""The docs read as a reference: the results page fits in 400 lines, and no prose paragraph runs past 8 lines
(a list item, and each paragraph of it, counts as one; tables, headings and code blocks do not)."""

from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MAX_PARAGRAPH_LINES = 8
MAX_RESULTS_LINES = 400
_ITEM = re.compile(r"\s*([-*]|\d+\.)\s")


def paragraphs(text: str) -> list[tuple[int, int]]:
    """(first line, lines) of each prose paragraph of a Markdown text."""
    found: list[list[int]] = []
    current = None
    in_code = False
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if stripped.startswith("```"):
            in_code, current = not in_code, None
            continue
        if in_code or not stripped or stripped.startswith(("|", "#", "![", "<")):
            current = None
            continue
        if current is None or _ITEM.match(line):
            current = [number, 0]
            found.append(current)
        current[1] += 1
    return [(first, n) for first, n in found]


def test_paragraphs_are_found():
    text = "# T\n\none\ntwo\n\n- a\n  b\n- c\n\n  d\n\n```bash\nx\ny\n```\n| t |\n"
    assert paragraphs(text) == [(3, 2), (6, 2), (8, 1), (10, 1)]


@pytest.mark.parametrize("doc", DOCS, ids=[p.name for p in DOCS])
def test_no_paragraph_runs_past_eight_lines(doc):
    long = [(first, n) for first, n in paragraphs(doc.read_text()) if n > MAX_PARAGRAPH_LINES]
    assert not long, f"{doc.name}: paragraphs (first line, lines) over {MAX_PARAGRAPH_LINES} lines: {long}"


def test_the_results_page_fits_in_400_lines():
    lines = len((ROOT / "docs" / "RESULTS.md").read_text().splitlines())
    assert lines <= MAX_RESULTS_LINES, f"docs/RESULTS.md has {lines} lines; at most {MAX_RESULTS_LINES}"
