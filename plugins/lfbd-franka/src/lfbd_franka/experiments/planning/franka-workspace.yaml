# App. A.6: the planning toy laid out in the Franka scene's table coordinates (metres:
# the arm's start, goal and workspace, the cube's footprint as a circle), its policy
# parameters in [0, 1]^6 mapped onto the workspace as the arm's are, the mixture
# fitted to the arm's 140 demonstrations. It trains in seconds; at the end every
# elite is re-simulated on the arm (constraints), as
# `lfbd search RUN --constraint franka-multimodal` does. Needs plugins/lfbd-franka.
name: planning-franka-workspace
seed: 0
evaluations: 100000      # the paper's budget (Sec. 5, App. A.3)
initial_samples: 10000
batch_size: 1000
environment:
  name: planning
  param_space: unit      # theta in [0, 1]^6 over the workspace, as on the arm
  n_states: 100          # the arm's waypoints
  start: [0.55, -0.3]
  goal: [0.55, 0.3]
  workspace: [[0.3, 0.8], [-0.4, 0.4]]
  # The cube (half-width 0.06 m) plus the hand's clearance: at this radius the toy
  # agrees best with the arm on which random paths are free (docs: reproducing).
  obstacles: [[0.55, 0.0, 0.13]]
  side_names: [near, far]   # left / right of start -> goal: the arm's modes
demos:
  environment: franka    # the 140 demonstrations of the arm (Fig. 14)
encoder:
  name: gmm-topm-likelihood
  n_components: 25       # as franka-multimodal (Table 3)
  m: 6
  likelihood_bins: 10
archive:
  name: hashed
emitters:
  - name: gaussian
    sigma: 0.1           # parameters live in [0, 1]
constraints:
  - franka-multimodal    # the environment of that experiment: the arm, kinematic
