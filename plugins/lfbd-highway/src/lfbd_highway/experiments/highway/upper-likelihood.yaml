# As upper.yaml, with the average likelihood as a 7th code dimension (Table 3).
base: upper.yaml
name: highway-upper-likelihood
encoder:
  name: gmm-topm-likelihood   # a new encoder: its section starts empty
  n_components: 10
  m: 6
  standardize: true      # as multimodal.yaml
  reg_covar: 0.1
  likelihood_bins: 10
