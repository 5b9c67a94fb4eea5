# The paper's App. A.7: planning with 12 demonstrations in four modes, K = 20, m = 6,
# the paper's budget (10^4 initial samples, 10^5 evaluations).
# Run from this folder: python make_demos.py demos.npz && lfbd run four-modes.yaml
name: four-modes
base: planning-multimodal
demos: {path: demos.npz}
encoder: {name: gmm-topm, n_components: 20, m: 6}
