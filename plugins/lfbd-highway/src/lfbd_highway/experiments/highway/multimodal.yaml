# Highway overtaking, multimodal demonstrations (Sec. 5, Fig. 9, Tables 2-3). Needs the
# lfbd-highway plugin: pip install -e plugins/lfbd-highway.
# Smoke run: lfbd run highway-multimodal --set evaluations=5000 --set initial_samples=1000
name: highway-multimodal
seed: 0
evaluations: 500000      # paper: 5 x 10^5
initial_samples: 10000   # paper: 10^4
batch_size: 1000
environment:
  name: highway
  demos: multimodal      # 20 pass on the left (upper), 20 on the right (lower), 151 states
  simulator: twin        # the batch simulator; highway-env: one episode at a time
constraints:             # every elite re-simulated in highway-env itself at the end
  - name: highway        # (the run's scene: its other keys come from `environment`)
    simulator: highway-env
encoder:
  name: gmm-topm
  n_components: 20       # paper: 20 multimodal, 10 single-mode
  m: 6
  standardize: true      # states in units of their spread (x spans 300 m, cos h 0.05)
  reg_covar: 0.1         # a covariance floor: lane-keeping noise is not out-of-distribution
archive:
  name: hashed
emitters:
  - name: gaussian
    sigma: 0.1           # parameters live in [-1, 1]
evaluator:
  name: local            # --workers N for Ray actors
