# As lower.yaml, with the average likelihood as a 7th code dimension (Table 3).
base: lower.yaml
name: highway-lower-likelihood
encoder:
  name: gmm-topm-likelihood
  likelihood_bins: 10
