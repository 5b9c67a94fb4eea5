# Table 3's Franka row (Sec. 5) and the toy-to-robot transfer (App. A.6), 3 seeds each,
# at the paper's budget with lfbd's default archive (`hashed`), and the transfer also
# with the `paper` profile (a CVT archive of 10^4 cells, see paper-planning.yaml). The
# transfer cells train on the planning toy in the arm's workspace and re-simulate every
# elite on the arm at the end (planning-franka-workspace's `constraints`). Needs
# plugins/lfbd-franka (skipped without it). About 50 min on 2 cores, most of it the
# direct runs (`--set` a smaller budget for a look).
name: franka
cells:
  - label: franka-direct
    experiment: franka-multimodal
    evaluator: {name: ray, workers: 2}
  - label: transfer
    experiment: planning-franka-workspace
    evaluator: {name: ray, workers: 2}
  - label: transfer-paper
    experiment: planning-franka-workspace
    evaluator: {name: ray, workers: 2}
    archive: {name: cvt, centroids: 10000}
seeds: [0, 1, 2]
metrics:
  - total_solutions
  - valid_solutions
  - constraints.franka.valid_solutions   # transfer: valid on the arm
  - constraints.franka.valid_in_both
  - wall_time_s
  - cpu_time_s
