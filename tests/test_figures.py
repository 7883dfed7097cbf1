"""Figures the README, studies/README.md and docs/ quote in a table are in the file they cite.

A table row with a ``source`` cell citing a committed results file (```field_study.md` §1``,
```benchmarks/results/cor_speed.md```) has every number of its figure columns (all but the
first, ``source`` and ``paper``, the seed paper's figures) checked against that file, in the
sections the cell names (``§1``, ``§2a``; the whole file without one): each must be written
there, or be a value there rounded to the figure's decimals (``1.142`` quotes as ``1.14``). A
figure left behind when its results file is regenerated fails here.

A paragraph of running text that cites exactly one results file (``benchmarks/results/adjust.md``)
has each of its decimal figures with a unit (``4.69 mm``, ``2.32 ms``, ``92.5 %``, ``1.3×``)
checked against that file the same way; and every results file any of these documents cites
exists.

What this does not check: that a number stands in the right row or column of the results file
(``0.75`` passes if any value in the section rounds to it), whole numbers in running text, nor
a paragraph that cites several files or none.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULT_DIRS = (ROOT / "studies" / "results", ROOT / "benchmarks" / "results")
QUOTING = [ROOT / "README.md", ROOT / "studies" / "README.md",
           *sorted((ROOT / "docs").glob("*.md"))]
NUMBER = re.compile(r"\d+(?:\.\d+)?")
CITATION = re.compile(r"`([\w/.-]+\.md)`((?:\s*,?\s*§\s*\w+)*)")


def _normal(text: str) -> str:
    """Thousands separators dropped (``10,000``), the minus sign as ``-``."""
    return re.sub(r"(?<=\d),(?=\d{3}\b)", "", text).replace("−", "-")


def _sections(path: Path, wanted: set[str]) -> str:
    """The text of the numbered sections ``wanted`` (``## 2a. ...``) of ``path``, or all of it."""
    text = path.read_text(encoding="utf-8")
    if not wanted:
        return text
    kept, keep, seen = [], False, set()
    for line in text.splitlines():
        heading = re.match(r"#+\s+(\d+[a-z]?)\.", line)
        if heading:
            keep = heading.group(1) in wanted
            seen.add(heading.group(1))
        elif line.startswith("#"):
            keep = False
        if keep:
            kept.append(line)
    assert wanted <= seen, f"{path.name} has no section {sorted(wanted - seen)}"
    return "\n".join(kept)


def _resolve(name: str) -> Path:
    if "/" in name:
        return ROOT / name
    found = [d / name for d in RESULT_DIRS if (d / name).is_file()]
    assert found, f"cited results file {name} is in neither studies/results nor benchmarks/results"
    return found[0]


def _decimals(number: str) -> int:
    return len(number.split(".")[1]) if "." in number else 0


def _quotes(figure: str, values: set[str]) -> bool:
    """Whether ``figure`` is one of ``values`` as written or rounded to its decimals."""
    d = _decimals(figure)
    return figure in values or any(_decimals(v) > d and f"{float(v):.{d}f}" == figure
                                   for v in values)


def quoted_rows(markdown: str) -> list[tuple[list[str], list[str]]]:
    """(header, cells) of every table row of ``markdown`` whose table has a ``source`` column."""
    rows, header = [], None
    for line in markdown.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = [c.lower() for c in cells]
        elif not set(line) <= set("|-: ") and "source" in header and len(cells) == len(header):
            rows.append((header, cells))
    return rows


def disagreements(markdown: str) -> list[str]:
    """Each figure of a cited table row that its results file does not hold, one line each."""
    out = []
    for header, cells in quoted_rows(markdown):
        citation = CITATION.search(cells[header.index("source")])
        if citation is None:
            continue
        path = _resolve(citation.group(1))
        sections = set(re.findall(r"§\s*(\w+)", citation.group(2)))
        values = set(NUMBER.findall(_normal(_sections(path, sections))))
        for column, cell in list(zip(header, cells, strict=True))[1:]:
            if column in ("source", "paper"):
                continue
            out += [f"{cells[0][:60]!r}: {figure} is not in {path.name} "
                    f"{' '.join('§' + s for s in sorted(sections))}"
                    for figure in NUMBER.findall(_normal(cell)) if not _quotes(figure, values)]
    return out


CITED_PATH = re.compile(r"((?:benchmarks|studies)/results/[\w.-]+\.md)")
PROSE_FIGURE = re.compile(r"(?<![\w.§-])(\d+\.\d+)(?=\s*(?:(?:mm|ms|s|x)\b|%|×))")
"""A decimal with a unit: ``%`` and ``×`` are not word characters, so no ``\\b`` after them
(with one, ``92.5 %`` followed by a space was never checked)."""


def _without_citing_parenthesis(text: str, name: str) -> str:
    """``text`` less the parenthesis around the citation of ``name`` (how it was measured)."""
    at = text.index(name)
    depth, start = 0, -1
    for i in range(at, -1, -1):
        depth += {")": 1, "(": -1}.get(text[i], 0)
        if depth < 0:
            start = i
            break
    if start < 0:
        return text
    depth = 0
    for j in range(start, len(text)):
        depth += {"(": 1, ")": -1}.get(text[j], 0)
        if depth == 0:
            return text[:start] + text[j + 1:]
    return text


def prose_disagreements(markdown: str) -> list[str]:
    """Each decimal figure with a unit of a one-citation paragraph its results file lacks.

    Paragraphs are split at blank lines and list items; the figures inside the parenthesis
    that holds the citation say how the results were measured and are left out.
    """
    out = []
    for paragraph in re.split(r"\n\s*\n|\n(?=\s*(?:\d+\.|-) )", markdown):
        cited = set(CITED_PATH.findall(paragraph))
        if paragraph.lstrip().startswith("|") or len(cited) != 1:
            continue
        name = cited.pop()
        values = set(NUMBER.findall(_normal((ROOT / name).read_text(encoding="utf-8"))))
        text = _without_citing_parenthesis(paragraph, name)
        out += [f"{paragraph.strip()[:60]!r}: {figure} is not in {name}"
                for figure in PROSE_FIGURE.findall(_normal(text))
                if not _quotes(figure, values)]
    return out


@pytest.mark.parametrize("document", QUOTING, ids=lambda p: str(p.relative_to(ROOT)))
def test_quoted_figures_agree_with_their_results_file(document: Path) -> None:
    text = document.read_text(encoding="utf-8")
    missing = sorted(name for name in set(CITED_PATH.findall(text)) if not (ROOT / name).is_file())
    assert missing == [], f"{document.name} cites results files that are not committed"
    assert disagreements(text) == []
    assert prose_disagreements(text) == []


def test_the_headline_tables_are_checked() -> None:
    readme = quoted_rows((ROOT / "README.md").read_text(encoding="utf-8"))
    studies = quoted_rows((ROOT / "studies" / "README.md").read_text(encoding="utf-8"))
    assert len(readme) >= 15 and len(studies) >= 15
    headline = [h for h, _ in readme if "geometric least squares (`--method geometric`)" in h]
    assert headline, "the accuracy headline compares the default with the geometric fit too"


def test_a_drifted_figure_in_running_text_fails() -> None:
    text = ("The nominal plan leaves {} mm (mean; `benchmarks/results/adjust_robust.md`), "
            "in 600 trials.")
    assert prose_disagreements(text.format("11.37")) == []
    assert len(prose_disagreements(text.format("11.38"))) == 1
    # a percentage and a ratio followed by a space (no word boundary after % or ×)
    share = ("It keeps the setting in {} % of the trials, and the loop is {}× as fast "
             "(`benchmarks/results/adjust_robust.md`).")
    assert prose_disagreements(share.format("61.5", "0.63")) == []
    assert len(prose_disagreements(share.format("61.7", "0.63"))) == 1
    assert len(prose_disagreements(share.format("61.5", "0.53"))) == 1


def test_a_drifted_figure_fails() -> None:
    table = ("| what | exodesign | paper | source |\n|---|---|---|---|\n"
             "| field | {} → 46.6 mm | 73.1 mm | `field_study.md` §1 |\n")
    assert disagreements(table.format("63.7")) == []
    assert len(disagreements(table.format("61.3"))) == 1       # the figure before the moving
    assert len(disagreements(table.format("63.8"))) == 1       # shoulder; not a rounding of 63.7
    wrong_section = table.format("63.7").replace("§1", "§4")
    assert len(disagreements(wrong_section)) == 2


def test_the_verdicts_wider_spiral_figures_are_the_studys() -> None:
    # The reason of a moving shoulder's fit quotes the median migration SDs of the 30°, 50° and
    # 70° spirals from studies/results/migration_motions.md: regenerating the study must not
    # leave the message behind.
    from exodesign.cor.quality import FitQuality

    text = (ROOT / "studies" / "results" / "migration_motions.md").read_text(encoding="utf-8")
    header = next(line for line in text.splitlines() if line.startswith("| motion |"))
    col = [c.strip() for c in header.strip("|").split("|")].index("median migration SD mm")
    sds = []
    for half in (30, 50, 70):
        row = next(line for line in text.splitlines() if line.startswith(f"| spiral {half}° |"))
        sds.append(f"{float(row.strip('|').split('|')[col]):.1f}")
    assert f"(median {' / '.join(sds)} mm at 30 / 50 / 70°)" in FitQuality._WIDER
