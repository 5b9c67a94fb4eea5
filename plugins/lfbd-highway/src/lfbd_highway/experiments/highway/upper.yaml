# Highway overtaking, single-mode demonstrations (upper side; Fig. 9 C/D, Tables 2-3).
base: multimodal.yaml
name: highway-upper
environment:
  name: highway
  demos: upper
encoder:
  name: gmm-topm
  n_components: 10
  m: 6
  standardize: true      # as multimodal.yaml
  reg_covar: 0.1
