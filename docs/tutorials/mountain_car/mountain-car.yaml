# MountainCarContinuous-v0 through the built-in gymnasium environment, learnt from
# six scripted demonstrations: three swing left first, three swing right first.
# Run from this folder (the demos path is relative to where lfbd runs):
#   python make_demos.py demos.npz && lfbd run mountain-car.yaml
name: mountain-car
seed: 0
evaluations: 20000
initial_samples: 2000
batch_size: 500
environment:
  name: gymnasium
  id: MountainCarContinuous-v0
  policy: {name: mlp, hidden: [8], bounds: [-1, 1]}
  max_steps: 300
  state: [0, 1]             # position, velocity: the whole observation
  success: terminated       # the car reached the flag within max_steps
  qd_score_offset: -30      # an episode costs at most 0.1 per step of full throttle
demos: {path: demos.npz}
encoder:
  name: gmm-topm
  n_components: 8
  m: 3
archive:
  name: hashed
emitters:
  - name: gaussian
    sigma: 0.2
evaluator:
  name: local
