"""Instructions follow the fit's verdict: no slider moves on the strength of an unusable fit.

Every COR that comes from a fit carries the fit's quality verdict (``good``, ``doubtful``,
``unusable``; :mod:`exodesign.cor.quality`). :func:`verdict_warnings` refuses a recommendation
from an ``unusable`` fit unless it is accepted explicitly (``accept_unusable``; CLI
``--accept-unusable``), names a ``doubtful`` one in a warning, and leaves CORs without a fit
(``--cor-mm``) alone: they have no verdict. A fit that is unusable only because part of the COR
is not determined is the business of the ``unobservable`` policy (``hold`` accepts it).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from exodesign.adjust.cors import Cor
from exodesign.device import Side
from exodesign.exceptions import AdjustmentError

_UNDETERMINED = "part of the COR is not determined"


def verdict_warnings(cors: Mapping[Side, Sequence[Cor]], *, accept_unusable: bool,
                     unobservable: str) -> list[str]:
    """Warnings for doubtful (and accepted unusable) fits; refuse an unusable one.

    Raises:
        AdjustmentError: a COR whose fit is ``unusable`` and ``accept_unusable`` is false: the
            message names the COR, the verdict and its reason.
    """
    out = []
    for cs in cors.values():
        for c in cs:
            reason = c.verdict_reason or "no reason given"
            if c.verdict == "unusable":
                if (not c.fully_observable and unobservable == "hold"
                        and reason.startswith(_UNDETERMINED)):
                    continue  # accepted by holding the undetermined directions
                if not accept_unusable:
                    raise AdjustmentError(
                        f"{c.label}: fit verdict 'unusable' ({reason}); no instructions from "
                        f"it: repeat the trial with a wider motion, or accept the fit "
                        f"explicitly (accept_unusable=True; CLI: --accept-unusable)")
                out.append(f"{c.label}: fit verdict 'unusable' ({reason}), accepted on "
                           f"request: the instructions rest on a fit the tool rejects")
            elif c.verdict == "doubtful":
                out.append(f"{c.label}: fit verdict 'doubtful' ({reason})")
    return out


def _mm(v: float | None) -> float | None:
    return None if v is None else round(v * 1e3, 6) + 0.0


def quality_json(c: Cor) -> dict[str, Any]:
    """``{label, verdict, reason, cor_mm, sd_mm}`` of one COR as planned on.

    A ``null`` verdict: no fit behind it; ``null`` components: not determined; with a prior,
    the posterior COR and SDs (:mod:`~exodesign.adjust.prior`).
    """
    known = np.abs(c.unobservable).sum(axis=1) < 1e-9
    cor = [_mm(float(v)) if k else None for v, k in zip(c.position, known, strict=True)]
    return {"label": c.label, "verdict": c.verdict, "reason": c.verdict_reason,
            "cor_mm": cor, "sd_mm": [_mm(v) for v in c.axis_sd()]}
