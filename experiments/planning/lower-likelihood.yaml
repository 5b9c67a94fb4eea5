# As lower.yaml, with the average likelihood as a 7th code dimension (Table 3).
base: lower.yaml
name: planning-lower-likelihood
encoder:
  name: gmm-topm-likelihood   # a new encoder: its section starts empty
  n_components: 10
  m: 6
  likelihood_bins: 10
