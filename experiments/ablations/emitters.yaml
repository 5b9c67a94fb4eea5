# Emitters at equal budgets on planning-multimodal: the paper's Gaussian mutation,
# Iso+LineDD and CMA-ME (5 CMA-ES instances of 200 solutions each per batch).
name: emitters
base: planning-multimodal
cells:
  - {label: gaussian, emitters: [{name: gaussian, sigma: 0.5}]}
  - {label: iso-line, emitters: [{name: iso-line, iso_sigma: 0.1, line_sigma: 0.2}]}
  - {label: cma-me-x5, emitters: [{name: cma-me, sigma0: 0.5}, {name: cma-me, sigma0: 0.5},
               {name: cma-me, sigma0: 0.5}, {name: cma-me, sigma0: 0.5},
                {name: cma-me, sigma0: 0.5}]}
seeds: [0, 1, 2]
metrics: [total_solutions, valid_solutions, qd_score, nearest_valid_mean, wall_time_s]
