# Table 1: wall and CPU time per experiment (planning; the highway experiments need the
# plugin and are skipped without it). wall_time_s is setup and search; a highway run's
# final re-check of every elite in highway-env is timing.constraints_s.
name: timing
grid:
  experiment: [planning-multimodal, planning-upper, planning-lower, highway-multimodal]
seeds: [0, 1, 2]
metrics: [wall_time_s, cpu_time_s, timing.constraints_s, rollouts_per_s, evaluations]
