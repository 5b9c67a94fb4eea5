# The planning rows of the paper's Tables 2-3 (and Table 1's times), each experiment
# with two archives: lfbd's default `hashed` (one cell per distinct code) and the
# `paper` profile, a CVT archive of 10^4 cells over the code box, which matches the
# paper's counts far more closely (see the docs' "Reproducing the paper").
name: paper-planning
cells:
  - {label: multimodal-hashed, experiment: planning-multimodal}
  - {label: multimodal-paper, experiment: planning-multimodal, archive: {name: cvt, centroids: 10000}}
  - {label: upper-hashed, experiment: planning-upper}
  - {label: upper-paper, experiment: planning-upper, archive: {name: cvt, centroids: 10000}}
  - {label: lower-hashed, experiment: planning-lower}
  - {label: lower-paper, experiment: planning-lower, archive: {name: cvt, centroids: 10000}}
  - {label: multimodal-likelihood-hashed, experiment: planning-multimodal-likelihood}
  - {label: multimodal-likelihood-paper, experiment: planning-multimodal-likelihood, archive: {name: cvt, centroids: 10000}}
  - {label: upper-likelihood-hashed, experiment: planning-upper-likelihood}
  - {label: upper-likelihood-paper, experiment: planning-upper-likelihood, archive: {name: cvt, centroids: 10000}}
  - {label: lower-likelihood-hashed, experiment: planning-lower-likelihood}
  - {label: lower-likelihood-paper, experiment: planning-lower-likelihood, archive: {name: cvt, centroids: 10000}}
seeds: [0, 1, 2]
metrics: [total_solutions, valid_solutions, wall_time_s, cpu_time_s]
