# Tables 2 and 3, highway rows (needs the lfbd-highway plugin; cells are reported as
# skipped without it). Paper budget: 5 x 10^5 evaluations per run, about 15-30 min each
# on 2 cores with --set evaluator.name=ray --set evaluator.workers=2.
name: highway-encodings
grid:
  experiment:
    - highway-multimodal
    - highway-upper
    - highway-lower
    - highway-multimodal-likelihood
    - highway-upper-likelihood
    - highway-lower-likelihood
seeds: [0, 1, 2]
metrics: [total_solutions, valid_solutions, qd_score, wall_time_s, cpu_time_s]
