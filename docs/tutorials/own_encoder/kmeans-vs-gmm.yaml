# The example k-means encoder against the paper's GMM encoder, at the paper's budget
# on planning-multimodal (K = 20 clusters or components, codes of length m = 6).
name: kmeans-vs-gmm
base: planning-multimodal
cells:
  - {label: gmm-topm}
  - {label: kmeans-topm, encoder: {name: kmeans-topm, n_clusters: 20, m: 6}}
seeds: [0, 1, 2]
metrics: [total_solutions, valid_solutions, qd_score, nearest_valid_mean, wall_time_s]
