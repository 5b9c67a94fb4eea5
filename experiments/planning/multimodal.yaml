# 2-D path planning, multimodal demonstrations (Sec. 5, Fig. 6 B/C, Table 2).
name: planning-multimodal
seed: 0
evaluations: 100000      # total budget, initial samples included (paper: 10^5)
initial_samples: 10000   # uniform samples before mutation (paper: 10^4)
batch_size: 1000
environment:
  name: planning
  demos: multimodal      # 14 above + 14 below the obstacle, 50 states each
encoder:
  name: gmm-topm
  n_components: 20       # K (paper: 20 for multimodal)
  m: 6                   # code length (paper: 6)
archive:
  name: hashed
emitters:
  - name: gaussian
    sigma: 0.5
evaluator:
  name: local
