# A small sweep to try a cluster with: 2 cells x 2 seeds of a short planning run.
name: two-by-two
base: planning-multimodal
grid:
  encoder.m: [4, 6]
seeds: [0, 1]
set:
  evaluations: 5000
  initial_samples: 1000
  plots: false
metrics: [total_solutions, valid_solutions]
resources_per_run: {CPU: 1}
max_retries: 3
