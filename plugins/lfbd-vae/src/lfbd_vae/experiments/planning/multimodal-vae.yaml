# 2-D path planning, multimodal demonstrations, with the VAE encoder (Sec. 5, Fig. 7; the
# third encoding of Tables 2-3). Ships with the lfbd-vae plugin.
# VAE codes are continuous: a CVT archive of 10^4 cells over the code box. Without
# free_bits and code_space the archive holds 17-50 elites (docs: The VAE and the baselines).
base: planning-multimodal
name: planning-multimodal-vae
encoder:
  name: vae
  latent_dim: 6          # the paper: the same encoding size as top-m
  iterations: 30000      # the paper: 30000
  free_bits: 1.0         # a KL floor per latent dimension: none collapses onto the prior
  code_space: principal  # codes along the demonstrations' principal directions (99 %)
archive:
  name: cvt
  centroids: 10000
  samples: 50000         # k-means points for the centroids: half ribs' default, half the time
