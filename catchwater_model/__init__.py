"""The part model: the vocabulary the game, the simulation and the viewer all speak.

- :mod:`.parts` — the catalogue of part types and their link tables.
- :mod:`.orientation` — the 24 grid-aligned rotations a part can be placed in.
- :mod:`.world` — placed parts, the link graph between them, ground zones; the placement rules.
- :mod:`.geometry` — meshes, collision surfaces, transducers and water levels of placed parts.

Pure Python and NumPy: it imports no ROS, and nothing above it (game, sim, viz). Its only project
import is :mod:`catchwater_msgs_py.codes`, the message constants its placement verdicts carry.
"""
