"""The paper's VAE encoder and learning baselines for lfbd, on torch.

- encoder ``vae`` ([`VAEEncoder`][lfbd_vae.VAEEncoder]): codes are VAE posterior means;
- ``lfbd baselines RUN`` ([`lfbd_vae.baselines_command`][lfbd_vae.baselines_command]):
  the VAE as a generator, GMR and a GAN ([`lfbd_vae.baselines`][lfbd_vae.baselines])
  beside the archive (the paper's Fig. 7, 11, 12).
"""

from lfbd_vae._encoder import VAEEncoder
from lfbd_vae._model import VAE

__all__ = ["VAE", "VAEEncoder"]
