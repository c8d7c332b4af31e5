# Default parameters of a Catchwater game (ROS 2 parameters file; every node reads its own section).
# `catchwater up --params FILE` / `catchwater demo --params FILE` take a file of this shape.
game:
  ros__parameters:
    # Grid cells (nx, ny, nz), 1 m each; at most nx players (zones are strips along x).
    size: [8, 8, 6]
    cell_size: 1.0
    min_players: 2
    max_players: 4
    # Seconds to wait for more players once min_players are seated (0: start at once).
    start_delay_s: 0.0
    # A silent player's turn passes after this many seconds (0: never).
    turn_timeout_s: 30.0
    # Who may start the rain: "any" seated player, or "all" of them.
    rain_rule: any
    # Rain intensity, mm/h over the world footprint (0: the simulation's default). Game rain is
    # torrential on purpose: 10 000 mm/h gives ~0.18 m3/s over 8 x 8 m, so a game is decided in minutes.
    # It also sets when pipes back up: a level pipe carries 3.6 catchers' rain (docs/flow.md).
    rain_intensity_mm_per_h: 10000.0
    # Simulated seconds of rain. Water reaches the ground through a pipe within seconds of landing in a
    # catcher and the tally waits for what is still on its way, so the length only sets the noise: over
    # 60 s each of two zones gets ~43 000 drops, +-0.5 %, far below one stolen column's 3 %.
    rain_duration_s: 60.0
    # Draw when, after the rain time, the simulation has sent no Scores for this long. A simulation slower
    # than real time says when its rain is over in simulated time (Scores.rain_over); while its reports
    # come the game waits for that word, however late. This only bounds how long a dead simulation holds
    # the table.
    score_wait_s: 30.0
    # Score lost per undo, m3 (about two seconds of one catcher's rain).
    undo_penalty_m3: 0.01
    # A win needs a score above fair share x (1 + margin), once min_delivered_m3 reached the ground.
    # One column of rain stolen from a rival and piped home moves each of two players by 1/32 of a fair
    # share (3.1 %; 6.3 % with four players): 2 % lets one steal decide, four times the rain's noise.
    margin: 0.02
    min_delivered_m3: 0.5
    # Per-player command rate limit: token bucket refill per second and depth.
    command_rate_per_s: 10.0
    command_burst: 20
    # Seed of the simulation's random source, sent with RainControl.
    seed: 1
    # SQLite journal of every accepted action ('' = a temporary file). The server key lives beside it.
    journal_path: ""
