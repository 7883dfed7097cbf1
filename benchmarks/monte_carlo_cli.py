"""The command line of the Monte-Carlo benchmarks: ``--mc N`` trials, ``--out FILE``.

``main_mc(doc, run, default_mc, result)`` parses both, runs ``run(N)`` (the result's Markdown)
and writes it to ``FILE`` (default ``benchmarks/results/<result>``), then prints it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def main_mc(doc: str | None, run: Callable[[int], str], default_mc: int, result: str) -> None:
    """Parse ``--mc`` and ``--out``, run, write the result and print it."""
    parser = argparse.ArgumentParser(description=(doc or "").splitlines()[0])
    parser.add_argument("--mc", type=int, default=default_mc)
    parser.add_argument("--out", type=Path, default=RESULTS / result)
    args = parser.parse_args()
    text = run(args.mc)
    args.out.write_text(text, encoding="utf-8")
    print(text)
