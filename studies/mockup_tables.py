"""Tables the two mock-up studies share (``mockup_2d.py``, ``mockup_3d.py``).

Imported by the studies as a sibling module (``python studies/mockup_2d.py`` puts ``studies/``
on the path; ``tests/test_studies.py`` does the same).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy.stats import spearmanr


def growth_table(truth: np.ndarray, err: Mapping[str, np.ndarray],
                 estimators: Sequence[tuple[str, str]], edges: Sequence[float]) -> list[str]:
    """Error (mean ± SD, mm) per bin of the preset's size, with its slope and Spearman ρ.

    Args:
        truth: the presets' CORs (n, 3), m.
        err: each estimator's errors (n,), m (NaN where it failed).
        estimators: (key of ``err``, row label), in row order.
        edges: the bins of ``|preset|``, mm: ``(0, tiny, e2, ...)``, the first bin the zero
            preset alone.
    """
    size = np.linalg.norm(truth, axis=1) * 1e3
    labels = ["0"] + [f"({edges[i]:g}, {edges[i + 1]:g}]" for i in range(1, len(edges) - 1)]
    labels[1] = f"(0, {edges[2]:g}]"
    lines = ["| estimator | " + " | ".join(f"{lab} mm" for lab in labels)
             + " | slope (mm per 10 mm) | Spearman ρ |",
             "|---|" + "---|" * (len(labels) + 2)]
    bins = np.digitize(size, edges[1:], right=True)
    for m, name in estimators:
        e = err[m] * 1e3
        ok = np.isfinite(e)
        cells = []
        for b in range(len(labels)):
            sel = ok & (bins == b)
            cells.append(f"{e[sel].mean():.3f} ± {e[sel].std(ddof=1):.3f}" if sel.sum() > 1
                         else (f"{e[sel].mean():.3f}" if sel.any() else "–"))
        if ok.sum() < 3:
            lines.append(f"| {name} | " + " | ".join(cells) + " | – | – |")
            continue
        slope = np.polyfit(size[ok], e[ok], 1)[0] * 10
        rho = spearmanr(size[ok], e[ok]).statistic
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {slope:+.3f} | {rho:+.2f} |")
    return lines
