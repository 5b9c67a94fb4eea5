# The highway-multimodal row driven by highway-env itself, one episode after the other,
# to set beside the same row of highway-encodings (trained on the batch twin, every
# elite re-checked in highway-env): the same archives. No final re-check here: the run
# is already highway-env's. About 40 min of CPU per run (1 h for the three seeds on 2
# cores with --parallel 2).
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
