# Franka Panda on PyBullet, 140 human-like demonstrations around the cube on both sides
# (Sec. 5, Fig. 8, Table 3's Franka row). Needs the lfbd-franka plugin:
# pip install -e plugins/lfbd-franka. At the paper's budget: lfbd run franka-multimodal --workers 2
# Smoke run: lfbd run franka-multimodal --set evaluations=3000 --set initial_samples=1000
name: franka-multimodal
seed: 0
evaluations: 100000      # paper: 10^5
initial_samples: 10000   # paper: 10^4
batch_size: 1000
environment:
  name: franka
  fidelity: kinematic    # or dynamic: position control, physics sub-steps per waypoint
encoder:
  name: gmm-topm-likelihood
  n_components: 25       # paper (Table 3): 25 components, 6 + likelihood
  m: 6
  likelihood_bins: 10
archive:
  name: hashed
emitters:
  - name: gaussian
    sigma: 0.1           # parameters live in [0, 1]
evaluator:
  name: local            # --workers N for Ray actors
