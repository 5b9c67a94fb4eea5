# As multimodal.yaml, with the average likelihood as a 7th code dimension (Table 3).
base: multimodal.yaml
name: highway-multimodal-likelihood
encoder:
  name: gmm-topm-likelihood   # a new encoder: its section starts empty
  n_components: 20
  m: 6
  standardize: true      # as multimodal.yaml
  reg_covar: 0.1
  likelihood_bins: 10
