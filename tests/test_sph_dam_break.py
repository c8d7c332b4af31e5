"""Dam break of a square column against Koshizuka & Oka's (1996) measured surge front."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from catchwater_sim.sph.params import SPHParams
from catchwater_sim.sph.scenes import dam_break

DATA = Path(__file__).parent / "data" / "dam_break_surge_front.csv"
COLUMN = 0.5  # m: 10 particles high and long at the game's 0.05 m spacing
WIDTH = 0.25  # m: 5 particles across, between free-slip side walls (the experiment is 2-D)
FRAME = 0.01  # s
TOLERANCE = 0.15  # relative, on Z = x_front / L, for 0.8 <= T <= 2.0 (the bound)


def surge_front(positions: np.ndarray, spacing: float) -> float:
    """x (m) of the leading edge on the floor: the foremost particle within two spacings of the ground,
    plus the half spacing it stands for."""
    low = positions[:, 2] < 2.0 * spacing
    return float(positions[low, 0].max()) + 0.5 * spacing


def test_surge_front_follows_the_experiment():
    params = SPHParams()
    rows_text = [line for line in DATA.read_text().splitlines() if line and not line.startswith("#")]
    assert rows_text[0] == "T,Z"
    measured = np.array([[float(v) for v in line.split(",")] for line in rows_text[1:]])
    fluid = dam_break(COLUMN, params, width=WIDTH)
    time_scale = math.sqrt(2.0 * params.gravity / COLUMN)  # 1/s: T = t · sqrt(2 g / L)
    rows = []
    t = 0.0
    while t * time_scale < 2.1:
        fluid.step_frame(FRAME)
        t += FRAME
        big_t = t * time_scale
        z_sim = surge_front(fluid.positions, params.spacing) / COLUMN
        if 0.8 <= big_t <= 2.0:
            z_exp = float(np.interp(big_t, measured[:, 0], measured[:, 1]))
            rows.append((big_t, z_sim, z_exp, z_sim / z_exp - 1.0))
    print("\n   T    Z_sim  Z_exp  error")
    for big_t, z_sim, z_exp, error in rows:
        print(f"{big_t:5.2f}  {z_sim:5.3f}  {z_exp:5.3f}  {error:+6.1%}")
    assert len(rows) >= 10
    worst = max(abs(row[3]) for row in rows)
    assert worst <= TOLERANCE, f"surge front off by {worst:.1%}"
    assert fluid.ledger.imbalance == 0 and fluid.ledger.lost == 0
