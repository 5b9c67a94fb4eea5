# As upper.yaml, with the average likelihood as a 7th code dimension (Table 3).
base: upper.yaml
name: highway-upper-likelihood
encoder:
  name: gmm-topm-likelihood
  likelihood_bins: 10
