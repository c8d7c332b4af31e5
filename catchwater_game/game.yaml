# Default parameters of a Catchwater game (ROS 2 parameters file; every node reads its own section).
# `catchwater up --params FILE` / `catchwater demo --params FILE` take a file of this shape.
game:
  ros__parameters:
    # Grid cells (nx, ny, nz), 1 m each; at most nx players (zones are strips along x).
    size: [8, 8, 6]
    cell_size: 1.0
    min_players: 2
    max_players: 4
    # Once min_players are seated, building starts this many seconds after the last join, unless the table
    # fills or every seated player said ready first (0: start as soon as min_players are seated). 20 s lets
    # a group of three or four sit down one by one.
    start_delay_s: 20.0
    # Seats the all-ready start waits for (0: none beyond min_players); `catchwater up` sets it to the
    # bots it starts plus --players N.
    expected_players: 0
    # A silent player's turn passes after this many seconds (0: never).
    turn_timeout_s: 30.0
    # Building turns after which the rain starts by itself (0: no limit). A whole round in which nobody
    # places a part (passes, time-outs) starts it too, so every game ends.
    max_build_turns: 60
    # Who may start the rain: "any" seated player, or "all" of them.
    rain_rule: any
    # Rain intensity, mm/h over the world footprint (0: the simulation's default). Game rain is
    # torrential on purpose: 10 000 mm/h gives ~0.18 m3/s over 8 x 8 m, so a game is decided in minutes.
    # It also sets when pipes back up: a level pipe carries 3.6 catchers' rain (docs/flow.md).
    rain_intensity_mm_per_h: 10000.0
    # Simulated seconds of rain. The verdict is the simulation's tally after it, once the water still on its
    # way has landed, so only what each structure carries counts, not how soon (docs/rules.md). 60 s holds
    # the rain's noise on the two zones' ratio under 1 % (bench/bench_verdict.py).
    rain_duration_s: 60.0
    # Draw when, after the rain time, the simulation has sent no Scores for this long. A simulation slower
    # than real time says when its rain is over in simulated time (Scores.rain_over); while its reports
    # come the game waits for that word, however late. This only bounds how long a dead simulation holds
    # the table.
    score_wait_s: 30.0
    # Score lost per undo, m3 (about two seconds of one catcher's rain).
    undo_penalty_m3: 0.01
    # A win needs a score above fair share x (1 + margin) at the tally, with min_delivered_m3 on the ground.
    # One column of rain stolen from a rival and piped home moves each of two players by 1/32 of a fair
    # share (3.1 %; 6.3 % with four players); 2 % lets one steal decide and stays clear of the rain's
    # noise (figures in docs/rules.md).
    margin: 0.02
    min_delivered_m3: 0.5
    # Per-player command rate limit: token bucket refill per second and depth.
    command_rate_per_s: 10.0
    command_burst: 20
    # Seed of the simulation's random source, sent with RainControl.
    seed: 1
    # SQLite journal of every accepted action ('' = a temporary file). The server key lives beside it.
    journal_path: ""
