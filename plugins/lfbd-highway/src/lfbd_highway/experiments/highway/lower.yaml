# Highway overtaking, single-mode demonstrations (lower side; Fig. 9 C/D, Tables 2-3).
base: multimodal.yaml
name: highway-lower
environment:
  name: highway
  demos: lower
encoder:
  name: gmm-topm
  n_components: 10
  m: 6
  standardize: true      # as multimodal.yaml
  reg_covar: 0.1
