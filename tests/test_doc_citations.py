"""The project's model document and the citations of it.

docs/environment.md is the project's reference for its model; code, tests, configs and docs cite its sections in
one form, ``docs/environment.md, "Heading"`` (several: ``"A" to "B"``, ``"A", "B"`` or ``"A" and "B"`` after the
comma; a line may break between two headings, never inside one). Every cited heading must exist, so that renaming a
heading breaks here rather than leaving a dangling citation. The design notes the project was built from are not
part of it: no file may cite them (the word of their title, built below so that this file does not hold it), and
the docs name the retired env version only in the model document's "Versions".
"""

from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
MODEL_DOC = ROOT / "docs" / "environment.md"

#: the document's name in a citation: its path, or in Markdown a link to it
_DOC = r"(?:docs/environment\.md|\]\((?:\.\./)?(?:docs/)?environment\.md\))"
#: a citation: the document, a comma, then one or more quoted headings joined by ",", ";", "and" or "to" (a joiner
#: may sit at a line break, after a comment's "#" or "#:")
_SEP = r"(?:\s|#:?|[,;]|\band\b|\bto\b)*"
CITATION = re.compile(_DOC + r",(?P<chain>(?:" + _SEP + r'"[^"\n]+")+)')
_CITATION_START = re.compile(_DOC + ",")
#: a Markdown link to a section of the document
ANCHOR = re.compile(r"\]\((?:\.\./)?(?:docs/)?environment\.md#([^)\s]+)\)")
_HEADING_IN_CHAIN = re.compile(r'"([^"\n]+)"')
_SPLIT_NEXT = re.compile(_SEP + r'"[^"]*\n')  # a quoted heading broken across a line: unreadable

#: the files whose citations are checked: the package, the tests (but this one, whose examples are not
#: citations), the configs, the examples, the docs
CITING = sorted(
    {
        *ROOT.glob("sb3_mets/**/*.py"),
        *ROOT.glob("tests/**/*.py"),
        *ROOT.glob("zoo_configs/*"),
        *ROOT.glob("examples/**/*.py"),
        *ROOT.glob("docs/*.md"),
        ROOT / "README.md",
    }
    - {pathlib.Path(__file__).resolve()}
)


def _rel(path: pathlib.Path) -> str:
    return path.relative_to(ROOT).as_posix()


_NOTES = "SP" + "EC"  # the design notes' name
NOTES_CITATION = re.compile(rf"\b{_NOTES}\b")
#: the files that must not cite the design notes: the package, the tests, the configs and the examples (README.md
#: and docs/*.md: below)
OWN = [
    p
    for p in CITING
    if not _rel(p).startswith("sb3_mets/experiments/")
    and p.suffix in {".py", ".md", ".yml", ".yaml"}
    and p.parent != ROOT / "docs"
    and p != ROOT / "README.md"
]
README_AND_DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def headings(path: pathlib.Path = MODEL_DOC) -> set[str]:
    """The Markdown headings of ``path``, outside code blocks."""
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.M | re.S)
    return {m.group(1).strip() for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*$", text, flags=re.M)}


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")


def citations(text: str) -> tuple[list[tuple[int, str]], list[int]]:
    """(line, heading) of every heading cited in ``text``, and the lines of citations that cannot be read."""
    found, unreadable = [], []
    for start in [m.start() for m in _CITATION_START.finditer(text)]:
        line = text.count("\n", 0, start) + 1
        m = CITATION.match(text, start)
        if m is None or _SPLIT_NEXT.match(text, m.end()):
            unreadable.append(line)
            continue
        found += [(line, h) for h in _HEADING_IN_CHAIN.findall(m.group("chain"))]
    return found, unreadable


def test_the_model_document_has_its_sections():
    assert {
        "The scenario",
        "One step",
        "Observation and state",
        "Reward and metrics",
        "Learners",
        "Protocol",
        "Versions",
    } <= headings()


def test_citations_are_parsed():
    text = 'a (docs/environment.md, "One step", phase 3) and\n# docs/environment.md, "The scenario" to\n# "Protocol"'
    assert citations(text) == ([(1, "One step"), (2, "The scenario"), (2, "Protocol")], [])
    assert citations('docs/environment.md, "Obs and\nstate"')[1] == [1]  # a heading broken across lines
    assert citations('docs/environment.md, "A" and "B\nC"')[1] == [1]
    assert citations("docs/environment.md, which says")[1] == [1]  # not the citation form
    assert citations('see docs/environment.md ("One step")') == ([], [])  # no comma: not a citation
    assert citations('the protocol ([environment.md](environment.md), "Protocol")') == ([(1, "Protocol")], [])
    assert slug("Observation and state") == "observation-and-state" and slug("What the rules imply") in {
        slug(h) for h in headings()
    }


@pytest.mark.parametrize("path", CITING, ids=_rel)
def test_every_citation_names_a_heading(path):
    known = headings()
    found, unreadable = citations(path.read_text(errors="replace"))
    assert not unreadable, f'{_rel(path)}: lines {unreadable}: a citation must read docs/environment.md, "Heading"'
    missing = [(line, h) for line, h in found if h not in known]
    anchors = {slug(h) for h in known}
    text = path.read_text(errors="replace")
    missing += [
        (text.count("\n", 0, m.start()) + 1, f"#{m.group(1)}") for m in ANCHOR.finditer(text) if m.group(1) not in anchors
    ]
    assert not missing, f"{_rel(path)}: cited headings not in docs/environment.md: {missing}; its headings: {sorted(known)}"


def test_the_code_cites_the_model_document():
    """The citations are there to check: the env's code names the sections it implements."""
    core = (ROOT / "sb3_mets" / "envs" / "core.py").read_text()
    assert {"One step", "Observation and state", "Reward and metrics"} <= {h for _, h in citations(core)[0]}


@pytest.mark.parametrize("path", OWN, ids=_rel)
def test_no_citation_of_the_design_notes(path):
    lines = [f"{i}: {line.strip()}" for i, line in enumerate(path.read_text().splitlines(), 1) if NOTES_CITATION.search(line)]
    assert not lines, f"{_rel(path)} cites the design notes, which are not part of the project: {lines}"


@pytest.mark.parametrize("path", README_AND_DOCS, ids=_rel)
def test_no_citation_of_the_design_notes_in_the_docs(path):
    lines = [f"{i}: {line.strip()}" for i, line in enumerate(path.read_text().splitlines(), 1) if NOTES_CITATION.search(line)]
    assert not lines, f"{_rel(path)} cites the design notes: {lines}"


@pytest.mark.parametrize("path", README_AND_DOCS, ids=_rel)
def test_the_retired_version_is_named_only_in_versions(path):
    """The retired env id appears in the docs only in the model document's "Versions" section."""
    text = path.read_text()
    if path == MODEL_DOC:
        text = re.sub(r"^## Versions\n.*?(?=^## |\Z)", "", text, flags=re.M | re.S)
    lines = [f"{i}: {line.strip()}" for i, line in enumerate(text.splitlines(), 1) if "METS-v0" in line]
    assert not lines, f'{_rel(path)} names METS-v0 outside docs/environment.md, "Versions": {lines}'
