"""The README and the pages of docs/: the README stays short, every page opens with what it
covers, every relative link and anchor between them resolves, every file of the checkout
they name exists, and so does every benchmark results file they quote."""
import re

import pytest

from support.models import ROOT

README = ROOT / "README.md"
PAGES = sorted((ROOT / "docs").glob("*.md"))
MAX_README_LINES = 300

#: [text](target) and ![alt](target), the target without a title
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
#: a path in the checkout (not a pattern: no * or <...> right after it)
PATH = re.compile(r"\b(?:model|fmu_src|flexbeam_tools|benchmarks|tests|examples|scenes)"
                  r"/[\w./-]*\w(?![\w*<])")


def prose(path):
    """The page without its code blocks (a link-like text in code is not a link)."""
    return FENCE.sub("", path.read_text())


def anchor(heading):
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path):
    return {anchor(h) for h in re.findall(r"^#{1,6} (.+)$", prose(path), re.M)}


def relative_links(path):
    for target in LINK.findall(prose(path)):
        if not re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            yield target


def test_the_readme_is_read_in_ten_minutes():
    lines = README.read_text().count("\n")
    assert lines <= MAX_README_LINES, f"README.md has {lines} lines: move sections to docs/"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_docs_page_opens_with_a_title_and_a_paragraph_on_what_it_covers(page):
    blocks = [b.strip() for b in page.read_text().split("\n\n") if b.strip()]
    assert blocks[0].startswith("# ") and "\n" not in blocks[0], f"{page.name}: no title"
    assert not blocks[1].startswith(("#", "|", "```", "-", "!")), \
        f"{page.name}: the title is not followed by a paragraph"


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: p.name)
def test_every_relative_link_points_to_a_file_and_heading_that_exist(page):
    for target in relative_links(page):
        file, _, fragment = target.partition("#")
        linked = (page.parent / file).resolve() if file else page
        assert linked.exists(), f"{page.name} links to {target}: no such file"
        if fragment and linked.suffix == ".md":
            assert fragment in anchors(linked), \
                f"{page.name} links to {target}: {linked.name} has no such heading"


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: p.name)
def test_every_benchmark_results_file_quoted_exists(page):
    for name in re.findall(r"benchmarks/results/([\w.-]+\.txt)", page.read_text()):
        assert (ROOT / "benchmarks" / "results" / name).exists(), \
            f"{page.name} quotes benchmarks/results/{name}, which no benchmark has written"


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: p.name)
def test_every_file_of_the_checkout_named_exists(page):
    missing = sorted({p for p in PATH.findall(page.read_text()) if not (ROOT / p).exists()})
    assert not missing, f"{page.name} names files that are not in the checkout: {missing}"


def test_the_anchor_of_a_heading_is_githubs():
    assert anchor("The runtime, and where it finds its Python") == \
        "the-runtime-and-where-it-finds-its-python"
    assert anchor("FMI 3.0") == "fmi-30"
    assert anchor("`flexbeam`: simulate") == "flexbeam-simulate"
