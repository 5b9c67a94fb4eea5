# The highway-multimodal row driven by highway-env itself, one episode after the other,
# to set beside the same row of highway-encodings (trained on the batch twin, every
# elite re-checked in highway-env): the same archives. No final re-check here: the run
# is already highway-env's. 36 min of CPU per run; with --parallel 3 the three seeds
# took 75 min on 2 cores (sharing them with other work).
name: highway-direct
cells:
  - label: highway-multimodal-highway-env
    experiment: highway-multimodal
    environment.simulator: highway-env
    constraints: []
seeds: [0, 1, 2]
metrics:
  - total_solutions
  - valid_solutions
  - analysis.beyond_demonstrations
  - modes.valid_elites_top_10pct_likelihood.left
  - modes.valid_elites_top_10pct_likelihood.right
  - qd_score
  - wall_time_s
  - cpu_time_s
