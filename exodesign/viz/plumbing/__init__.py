"""meshcat plumbing: window, live server, static HTML, rendering, primitives, framing.

Scenes (:mod:`exodesign.viz.scenes`) are built on it.
"""
