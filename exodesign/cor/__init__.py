"""Centre-of-rotation (COR) estimation with honest uncertainty.

``fit_trial`` turns one trial's readings into the COR in the arm's KCF (the misalignment);
``fit_points`` fits measured points; ``fit_segments`` fits angular windows of a trial;
``kcr_bound`` says how precise a planned protocol can be; ``fit_file`` sniffs, reads and fits
a file the way every command does. Every estimator returns a :class:`CorFit`.
"""

from exodesign.cor.algebraic import SphereEstimate, hyper, kasa
from exodesign.cor.bounds import kcr_bound, protocol_bound
from exodesign.cor.fit import METHODS, fit_points, fit_trial
from exodesign.cor.fit_file import FileFit, fit_file
from exodesign.cor.result import CorFit
from exodesign.cor.segments import fit_segments
from exodesign.cor.selfcal import CATALOGUE as CALIBRATION_PARAMETERS

__all__ = [
    "CALIBRATION_PARAMETERS",
    "METHODS",
    "CorFit",
    "FileFit",
    "SphereEstimate",
    "fit_file",
    "fit_points",
    "fit_segments",
    "fit_trial",
    "hyper",
    "kasa",
    "kcr_bound",
    "protocol_bound",
]
