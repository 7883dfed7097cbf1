"""Trials: one arm's joint readings with metadata; reading (``read_trial``) and writing."""

from exodesign.trial.model import Trial
from exodesign.trial.read import (
    POINT_COLUMNS,
    TRIAL_COLUMNS,
    TrialWarning,
    parse_points_csv,
    parse_trial_csv,
    read_points_csv,
    read_trial_csv,
    sniff_csv_kind,
)
from exodesign.trial.sources import read_trial
from exodesign.trial.write import trial_csv_text, write_trial_csv

__all__ = [
    "POINT_COLUMNS",
    "TRIAL_COLUMNS",
    "Trial",
    "TrialWarning",
    "parse_points_csv",
    "parse_trial_csv",
    "read_points_csv",
    "read_trial",
    "read_trial_csv",
    "sniff_csv_kind",
    "trial_csv_text",
    "write_trial_csv",
]
