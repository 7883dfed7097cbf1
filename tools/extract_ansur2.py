"""One-off, development-time extraction of the ANSUR II columns exodesign ships.

Reads the two public ANSUR II files (2012 U.S. Army Anthropometric Survey, public release; a
U.S. Government work) and writes ``exodesign/data/ansur2/ansur2_shoulder.csv`` with only the
columns the population model needs. Run once from the repository root:

    python tools/extract_ansur2.py /path/to/data/ansur2

The package never reads the original files: it reads the compact copy written here.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

COLUMNS = ("acromialheight", "biacromialbreadth", "chestdepth", "iliocristaleheight")
SOURCES = (("ANSUR_II_FEMALE_Public.csv", "SubjectId", "F"),
           ("ANSUR_II_MALE_Public.csv", "subjectid", "M"))
OUT = Path(__file__).resolve().parents[1] / "exodesign" / "data" / "ansur2" / "ansur2_shoulder.csv"


def main(src_dir: Path) -> None:
    """Extract the columns from the two public files in ``src_dir``."""
    rows = []
    for name, id_col, prefix in SOURCES:
        with (src_dir / name).open(encoding="latin-1", newline="") as fh:
            for rec in csv.DictReader(fh):
                sex = rec["Gender"].strip().lower()
                if sex not in ("female", "male"):
                    raise SystemExit(f"{name}: unexpected Gender {rec['Gender']!r}")
                values = [str(int(rec[c])) for c in COLUMNS]    # whole millimetres
                rows.append([f"{prefix}{int(rec[id_col])}", sex, *values])
    ids = [r[0] for r in rows]
    if len(set(ids)) != len(ids):
        raise SystemExit("subject ids are not unique")
    with OUT.open("w", encoding="utf-8", newline="\n") as fh:
        fh.write("# ANSUR II (2012 U.S. Army Anthropometric Survey), public release; "
                 "U.S. Government work. Columns in mm. See README.md.\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["subject", "sex", *(f"{c}_mm" for c in COLUMNS)])
        w.writerows(rows)
    print(f"wrote {len(rows)} people to {OUT}")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python tools/extract_ansur2.py /path/to/data/ansur2")
    main(Path(sys.argv[1]))
