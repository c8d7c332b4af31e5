"""``python -m catchwater_sim``: the ``sim`` node (same as the ``catchwater-sim`` console script)."""

from catchwater_sim.node import main

main()
