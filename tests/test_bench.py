"""`make bench`'s report: what each benchmark prints lands in docs/benchmarks.md, generated."""

from __future__ import annotations

from bench.__main__ import BEGIN, BENCHMARKS, DOC, END, document, run, section, sections_of


def test_a_benchmarks_printout_becomes_its_section_and_replaces_only_its_own() -> None:
    def fake() -> None:
        print("loop / raw  1.23")

    printout, wall = run("twin", fake)
    assert printout == "loop / raw  1.23\n" and wall >= 0.0
    doc = "Bench.\n\nThe twin's loop against a raw rollout.\n"
    twin = section("twin", doc, printout, wall, "a machine")
    assert "The twin's loop against a raw rollout." not in twin  # the first paragraph only
    assert twin.startswith("### `bench/twin.py`\n\nBench.\n\nRan ") and "a machine" in twin
    assert "```\nloop / raw  1.23\n```" in twin
    text = document("# Benchmarks\n\nProse.\n", {"twin": twin})
    assert text.startswith("# Benchmarks\n\nProse.\n") and BEGIN in text and END in text
    ratios = section("ratios", "Ratios.", "command / loop  3.0\n", 1.0, "another")
    again = document(text + "After.\n", {"ratios": ratios})
    assert sections_of(again) == {"twin": twin, "ratios": ratios}  # twin kept, ratios added
    assert again.index("bench/twin.py") < again.index("bench/ratios.py")  # BENCHMARKS' order
    assert again.endswith("After.\n") and again.count(BEGIN) == 1


def test_the_benchmarks_document_holds_a_generated_part() -> None:
    """docs/benchmarks.md has its markers (`make bench` writes between them) and every
    section in it names a benchmark that exists."""
    text = DOC.read_text()
    assert text.count(BEGIN) == 1 and text.count(END) == 1
    assert set(sections_of(text)) <= set(BENCHMARKS)
