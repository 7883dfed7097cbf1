"""Optical motion capture: TRC/C3D markers, functional joint centres, KCF registration.

``functional_centre(read_markers("trial.c3d"), ("C7", "SJN", "T8"), ("UA1", "UA2", "UA3"))``
gives the joint centre of the upper-arm markers in the frame of the first three (SCoRE by
default; ``sara`` and ``sphere`` too). :func:`register_kcf` locates a device arm's KCF in that
frame from markers on the device, so the centre compares with ``exodesign fit``'s ``cor_mm``.
"""

from exodesign.mocap.analysis import functional_centre, read_markers, to_proximal
from exodesign.mocap.frames import (
    KcfRegistration,
    cluster_poses,
    kabsch,
    register_kcf,
    segment_frame,
)
from exodesign.mocap.functional import METHODS, JointCentre, fit_sphere, joint_centre
from exodesign.mocap.markers import MarkerData

__all__ = [
    "METHODS",
    "JointCentre",
    "KcfRegistration",
    "MarkerData",
    "cluster_poses",
    "fit_sphere",
    "functional_centre",
    "joint_centre",
    "kabsch",
    "read_markers",
    "register_kcf",
    "segment_frame",
    "to_proximal",
]
