# 2-D path planning, single-mode demonstrations (lower side; Fig. 6 D/E, Table 2).
base: multimodal.yaml
name: planning-lower
environment:
  name: planning
  demos: lower
encoder:
  name: gmm-topm
  n_components: 10       # paper: 10 for the single-mode sets
  m: 6
