# The pursuit game as a BenchMARL task (baselines.marl_task.TaskConfig).
defaults:
  - pursuit_pursuit_config
  - _self_

# Game options: PursuitConfig fields (empty: the paper's game, 20 predators, 10x10).
game: {}
# "team": every predator gets its world's mean reward; "own": its own.
reward: team
# Reward per step a prey is encircled, split over the predators.
capture_bonus: 0.0
# The global state of centralised critics: "prey_centred" or "grid".
state: prey_centred
