# Tables 2 and 3, highway rows (needs the lfbd-highway plugin; cells are reported as
# skipped without it). Paper budget: 5 x 10^5 evaluations per run on the batch twin of
# the scene, re-checked in highway-env at the end (the configs' `constraints`, under
# `recheck`: every valid elite and 2000 others): a multimodal run holds about 110 000
# elites, 26 000 to 33 000 of them valid, so 28 000 to 35 000 episodes of re-check; `--set
# recheck=all` re-checks every elite, `--set constraints=[]` none (all 18 runs: 8 min).
# `--set environment.simulator=highway-env --set constraints=[]` drives highway-env
# itself.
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
metrics:
  - total_solutions
  - valid_solutions
  - constraints.highway.valid_solutions    # valid when re-simulated in highway-env
  - constraints.highway.valid_only_here    # valid on the twin only
  - constraints.highway.valid_only_there   # valid in highway-env only
  - constraints.highway.disagreement_bound_95  # 95 % bound on the unchecked that would disagree
  - analysis.beyond_demonstrations        # valid elites less likely than every demo
  - modes.valid_elites_top_10pct_likelihood.left    # the likeliest tenth, by side
  - modes.valid_elites_top_10pct_likelihood.right
  - qd_score
  - wall_time_s
  - timing.constraints_s
  - cpu_time_s
