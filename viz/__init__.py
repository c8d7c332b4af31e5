"""The Rerun bridge: the ``viz`` node logs the game and the simulation to one Rerun recording.

Entity paths are defined in :mod:`viz.paths`; the tree, timelines, command
lines and measured figures are described in ``docs/viz.md``.
"""
