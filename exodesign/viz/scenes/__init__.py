"""Scenes a person reads: a COR fit, a population, the device.

Built on :mod:`exodesign.viz.plumbing`.
"""
