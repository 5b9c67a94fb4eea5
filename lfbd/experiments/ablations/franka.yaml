# Table 3's Franka row (Sec. 5): the franka-multimodal experiment at the paper's
# budget on 2 Ray workers, 3 seeds. Needs plugins/lfbd-franka (skipped without it).
name: franka
cells:
  - label: franka-direct
    experiment: franka-multimodal
    evaluator: {name: ray, workers: 2}
seeds: [0, 1, 2]
metrics: [total_solutions, valid_solutions, wall_time_s, cpu_time_s]
