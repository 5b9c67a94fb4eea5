# Reacher-v5 (MuJoCo) through the built-in gymnasium environment, learnt from ten
# scripted demonstrations that reach one target two ways: elbow up, elbow down.
# Run from this folder (the demos path is relative to where lfbd runs):
#   python make_demos.py demos.npz && lfbd run reacher.yaml
name: reacher
seed: 0
evaluations: 20000
initial_samples: 2000
batch_size: 500
environment:
  name: gymnasium
  id: Reacher-v5
  # A linear map from the observation (which holds the fingertip-to-target vector)
  # to the two torques. In 5000 episodes an 8-unit MLP (bounds 1 or 3) found no
  # valid elite, this map 3 (one way); in 20 000 it finds both ways.
  policy: {name: linear, bounds: [-10, 10]}
  max_steps: 50
  reset_seed: 0             # every episode: the same start and target
  state: [0, 1, 2, 3]       # cos q1, cos q2, sin q1, sin q2
  # valid: the fingertip ends within 3 cm of the target (info reward_dist = -distance)
  success: {info_key: reward_dist, at_least: -0.03}
  modes: {state: 3, positive: elbow-up, negative: elbow-down}   # sign of sin q2
  qd_score_offset: -100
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
