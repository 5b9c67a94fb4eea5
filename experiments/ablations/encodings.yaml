# Tables 2 and 3, planning rows: top-m vs top-m + likelihood vs the VAE, on multimodal /
# upper / lower demonstrations, paper budget, 3 seeds. The highway rows: highway-encodings.yaml.
name: encodings
grid:
  experiment:
    - planning-multimodal
    - planning-upper
    - planning-lower
    - planning-multimodal-likelihood
    - planning-upper-likelihood
    - planning-lower-likelihood
    - planning-multimodal-vae        # skipped without lfbd-vae (requires, below)
    - planning-upper-vae
    - planning-lower-vae
seeds: [0, 1, 2]
requires:
  planning-multimodal-vae: lfbd-vae
  planning-upper-vae: lfbd-vae
  planning-lower-vae: lfbd-vae
metrics: [total_solutions, valid_solutions, qd_score, wall_time_s, cpu_time_s]
