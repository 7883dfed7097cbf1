"""Development-time check: figures the documents quote that a re-run took out of a results file.

After results files are regenerated, lists for every paragraph of README.md, studies/README.md
and docs/*.md that names a changed results file the decimal numbers it holds that the file's
version at ``BASE`` had and the new one has not: candidates for a stale quote (a paragraph
citing several files, which ``tests/test_figures.py`` cannot check, included). Run from the
repository root:

    python tools/stale_figures.py [BASE]        # BASE: a git revision, default main
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

NUMBER = re.compile(r"\d+\.\d+")


def main() -> None:
    """Print one line per paragraph with figures its results file no longer holds."""
    base = sys.argv[1] if len(sys.argv) > 1 else "main"
    root = Path.cwd()
    changed = subprocess.run(["git", "diff", "--name-only", base, "--", "benchmarks/results",
                              "studies/results"], capture_output=True, text=True,
                             check=True).stdout.split()
    documents = [root / "README.md", root / "studies" / "README.md",
                 *sorted((root / "docs").glob("*.md"))]
    for name in (f for f in changed if f.endswith(".md")):
        old = subprocess.run(["git", "show", f"{base}:{name}"], capture_output=True,
                             text=True, check=False).stdout
        gone = set(NUMBER.findall(old)) - set(NUMBER.findall((root / name).read_text()))
        for document in documents:
            for paragraph in re.split(r"\n\s*\n", document.read_text()):
                if Path(name).name not in paragraph:
                    continue
                hits = sorted({x for x in NUMBER.findall(paragraph) if x in gone})
                if hits:
                    print(f"{document.relative_to(root)} [{Path(name).name}]: {' '.join(hits)}"
                          f" :: {paragraph.strip()[:70]!r}")


if __name__ == "__main__":
    main()
