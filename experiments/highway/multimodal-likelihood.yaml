# As multimodal.yaml, with the average likelihood as a 7th code dimension (Table 3).
base: multimodal.yaml
name: highway-multimodal-likelihood
encoder:
  name: gmm-topm-likelihood
  likelihood_bins: 10
