# App. A.5.2: K = 20, 10, 5 mixture components on the multimodal demonstrations with the
# paper's code sizes (7 = 6 + likelihood for K = 20 and 10; 4 = 3 + likelihood for K = 5).
name: gmm-components
base: planning-multimodal-likelihood
cells:
  - {label: K20-m6+L, encoder.n_components: 20, encoder.m: 6}
  - {label: K10-m6+L, encoder.n_components: 10, encoder.m: 6}
  - {label: K5-m3+L, encoder.n_components: 5, encoder.m: 3}
seeds: [0, 1, 2]
metrics: [total_solutions, valid_solutions, coverage, qd_score]
