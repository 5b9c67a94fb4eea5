# The highway rows of highway-encodings.yaml with the mixture fitted on standardised
# states (encoder.standardize: a StandardScaler fitted on the demonstration states).
# Unscaled, the demonstrations' (cos h, sin h) are so peaked that every valid elite is
# less likely than every demonstration ("beyond the demonstrations"); standardised,
# the position dimensions weigh as much as the heading's.
name: highway-standardize
grid:
  experiment:
    - highway-multimodal
    - highway-upper
    - highway-lower
    - highway-multimodal-likelihood
    - highway-upper-likelihood
    - highway-lower-likelihood
set:
  encoder.standardize: true
seeds: [0, 1, 2]
metrics:
  - total_solutions
  - valid_solutions
  - constraints.highway.valid_solutions
  - constraints.highway.valid_only_here
  - constraints.highway.valid_only_there
  - analysis.beyond_demonstrations
  - modes.valid_elites_top_10pct_likelihood.left
  - modes.valid_elites_top_10pct_likelihood.right
  - qd_score
  - wall_time_s
  - timing.constraints_s
