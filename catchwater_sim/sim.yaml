# Defaults of the simulation node (ROS 2 parameters file: pass with --ros-args --params-file).
# The reasons for each value are in catchwater_sim/config.py (SimConfig); units are SI unless named.
sim:
  ros__parameters:
    # Rain when the game's RainControl gives no intensity, mm/h over the world footprint.
    rain_intensity_mm_h: 10000.0
    # Published frames per simulated second.
    frame_rate_hz: 30.0
    # Simulated seconds per wall second the node aims at (1: real time; more: a faster game of bots).
    speed: 1.0
    # Hard cap on live particles.
    particle_budget: 10000
    # Time constant of the transducer averaging, s (63 % of a step change after this long).
    transducer_tau_s: 1.0
    # Most a level pipe part passes on, m3/s: the full-bore flow of the drain below (Manning, 2 % fall).
    pipe_capacity_m3_s: 0.01
    # Inner diameter of the drain the network's water runs in, m (the pipes are drawn 0.4 m wide).
    pipe_bore_m: 0.106
    # Random seed when the game's RainControl gives none.
    seed: 0
    # Numba threads for the SPH kernels; 0: numba's default (one per core). See config.py for why 1.
    threads: 1
    # FlowState, Scores and SimStats per second (the state file is written as often).
    status_rate_hz: 10.0
    # State file that carries the scores across a restart; empty for none.
    state_file: ""
    # The tally waits until all but this fraction of the fallen rain has landed (or 6 simulated s).
    tally_settled_fraction: 0.001
    # Log of the rain time each world revision took effect at (JSON lines); empty for none.
    revision_log: ""
    # An earlier game's revision log: replay its revisions at the same rain times; empty for none.
    revision_schedule: ""
    # SPH overrides, one per SPHParams field, e.g.:  sph.spacing: 0.05
