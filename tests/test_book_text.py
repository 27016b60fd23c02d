"""The numbers typed in the book's Markdown pages agree with the library.

The chapters glue every number from the computation, but a Markdown page (the glossary, the
introduction) has no kernel to glue from, so the few numbers it states are typed. Each one is
a constant of the library or of the paper; these tests read the page and compare, so that a
change of the constant cannot leave a page saying something else.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import robsat_lib as rs
from robsat_lib import paper
from robsat_lib import stability as st

BOOK = Path(__file__).resolve().parents[1] / "book"


def entry(text: str, term: str) -> str:
    """The body of the glossary entry ``term`` (its indented lines)."""
    lines = text.splitlines()
    start = lines.index(term) + 1
    while not lines[start].startswith("  "):  # further term lines of the same entry
        start += 1
    body = []
    for line in lines[start:]:
        if line and not line.startswith("  "):
            break
        body.append(line)
    return "\n".join(body)


@pytest.fixture(scope="module")
def glossary() -> str:
    return (BOOK / "glossary.md").read_text(encoding="utf-8")


def powers_of_ten(text: str) -> list[float]:
    return [10.0 ** int(e) for e in re.findall(r"10\^\{(-?\d+)\}", text)]


def test_glossary_margin_floor_states_the_two_thresholds_of_the_checker(glossary):
    floor, search = powers_of_ten(entry(glossary, "margin floor"))
    assert floor == st.MARGIN_TOL and "st.MARGIN_TOL" in entry(glossary, "margin floor")
    assert search == st.SEARCH_MARGIN and "st.SEARCH_MARGIN" in entry(glossary, "margin floor")


def test_glossary_vertex_count_is_that_of_the_building(glossary):
    k = rs.three_story().K
    text = entry(glossary, "vertex")
    assert f"({2 ** k} for the building's" in text
    assert len(rs.three_story().vertices(-0.4, 0.4)) == 2 ** k


def test_glossary_and_intro_quote_the_papers_force_limit_and_peak(glossary):
    assert f"{paper.U_MAX:g} N" in entry(glossary, "LQR")
    assert f"{paper.PGA_G:g} g" in entry(glossary, "reading of the record")
    intro = (BOOK / "intro.md").read_text(encoding="utf-8")
    assert f"${paper.PGA_G:g}\\,g$" in intro


def test_entry_reads_one_glossary_entry():
    text = "```{glossary}\nfirst\nalias\n  one 10^{-3}\n  two\n\nsecond\n  three\n```"
    assert entry(text, "first") == "  one 10^{-3}\n  two\n"
    assert powers_of_ten(entry(text, "first")) == [1e-3]
    assert entry(text, "second").strip() == "three"
