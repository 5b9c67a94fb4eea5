# Archives at equal budgets on planning-multimodal: the sparse hashed archive (one cell
# per code), a CVT archive over the code box, and a grid over a smaller code (K=10, m=3:
# 11^3 cells) beside a hashed archive on that same code.
name: archives
base: planning-multimodal
cells:
  - {label: hashed, archive: {name: hashed}}
  - {label: cvt-10000, archive: {name: cvt, centroids: 10000}}
  - {label: hashed-K10-m3, encoder.n_components: 10, encoder.m: 3, archive: {name: hashed}}
  - {label: grid-K10-m3, encoder.n_components: 10, encoder.m: 3, archive: {name: grid}}
seeds: [0, 1, 2]
metrics: [total_solutions, valid_solutions, qd_score, nearest_valid_mean, wall_time_s]
