# The demo's game (`catchwater demo` without --params), laid over game.yaml and sim.yaml:
# a 4 x 4 x 4 world, so that two bots' few parts decide a game within a few minutes on 2 cores.
# Each player's zone is 2 x 4 m; a catcher stealing a rival's 1 m2 column moves 1/8 of a fair share.
game:
  ros__parameters:
    size: [4, 4, 4]
    max_players: 2
    turn_timeout_s: 10.0
    # 40 s: ~7 000 drops per zone (+-1.2 %); a stolen column piped home moves each player by 12.5 %.
    rain_duration_s: 40.0
    min_delivered_m3: 0.3
    # Four times the rain's noise, well under one steal: the bots' structures decide.
    margin: 0.05
sim:
  ros__parameters:
    particle_budget: 6000
