"""The VAE network: an MLP encoder to a diagonal Gaussian posterior, an MLP decoder
with a learned per-output noise scale (App. A.3.1: hidden layers 256-128-64-64-32)."""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Iterator, Sequence

import torch
from torch import nn

from lfbd.utils import cpu_share

__all__ = ["DEFAULT_THREADS", "VAE", "flushing_subnormals", "mlp", "share_threads"]


#: torch intra-op threads the plugin's networks use unless told otherwise. They are
#: small (widths of a few hundred, batches of a few dozen demonstrations), so a step
#: costs torch's per-op overhead more than arithmetic: on the project's 2-core
#: machine 3000 training steps took 33.3 s on one thread and 30.4 s on two, but next
#: to another busy process 31.6 s on one thread and over 100 s on two, whose
#: threads spin against it.
DEFAULT_THREADS = 1


def share_threads(threads: int | None = DEFAULT_THREADS) -> None:
    """Sets torch's intra-op threads to ``threads`` (``None``: as many as the share),
    never more than this process's share of the cores
    ([`lfbd.utils.cpu_share`][lfbd.utils.cpu_share]): a sweep worker or a Ray
    actor has fewer than the machine, and threads beyond the share spin against the
    processes beside it."""
    share = cpu_share() if threads is None else min(threads, cpu_share())
    if torch.get_num_threads() != share:
        torch.set_num_threads(share)


#: A float32 subnormal: reads as zero while subnormals are flushed.
_SUBNORMAL = 1e-40


def _subnormals_flushed() -> bool:
    return torch.tensor(_SUBNORMAL, dtype=torch.float32).mul(1.0).item() == 0.0


@contextlib.contextmanager
def flushing_subnormals() -> Iterator[None]:
    """Within the block, the CPU treats float subnormals (magnitudes below about
    1.2e-38) as zero on the calling thread, then goes back to what it did before.

    Why training needs it: the ReLU units that no demonstration switches on (for the
    planning VAE about two parameters in three get a zero gradient) keep the first
    moment of their Adam state decaying by 0.9 a step. It reaches the subnormal
    range within a few hundred steps and then stays there, at the smallest
    subnormal, which rounds back to itself. Arithmetic on subnormals costs the CPU
    some hundred cycles per number, and Adam touches those ~6·10^4 numbers every
    step: on the project's 2-core machine a step took 9.6 ms instead of 6.3 ms, the
    optimiser 4.3 ms of it instead of 0.65 ms. Flushed, the stuck moments are zero,
    which moves no parameter either. The mode belongs to a thread: with more than
    one torch thread, the others keep their own. On a CPU that cannot flush
    (``torch.set_flush_denormal`` returns False there) the block runs unchanged."""
    before = _subnormals_flushed()
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(before)


def mlp(
    widths: Sequence[int], activation: type[nn.Module] = nn.ReLU, **kwargs: float
) -> nn.Sequential:
    """Linear layers of the given widths, ``activation(**kwargs)`` between them
    (none after the last)."""
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(itertools.pairwise(widths)):
        layers.append(nn.Linear(fan_in, fan_out))
        if i < len(widths) - 2:
            layers.append(activation(**kwargs))
    return nn.Sequential(*layers)


class VAE(nn.Module):
    """``x (n, input_dim) -> q(z | x) = N(mu, diag(exp(log_var)))``, ``z -> x``.

    Args:
        input_dim: Length of one flattened, normalised trajectory.
        latent_dim: ``d_z``.
        hidden: Encoder widths; the decoder uses them in reverse.
    """

    def __init__(self, input_dim: int, latent_dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        hidden = list(hidden)
        self.encoder = mlp([input_dim, *hidden])
        self.encoder.append(nn.ReLU())
        self.to_posterior = nn.Linear(hidden[-1], 2 * latent_dim)
        self.decoder = mlp([latent_dim, *reversed(hidden), input_dim])
        #: log standard deviation of the decoder's Gaussian, one per output.
        self.log_scale = nn.Parameter(torch.zeros(input_dim))
        self.latent_dim = latent_dim

    def posterior(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mu, log_var)``, each ``(n, latent_dim)``."""
        mu, log_var = self.to_posterior(self.encoder(x)).chunk(2, dim=1)
        return mu, log_var.clamp(-20.0, 10.0)

    def log_likelihood(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """``(n,)`` ``log p(x | z)`` under the decoder's diagonal Gaussian."""
        scale = self.log_scale.exp()
        residual = (x - self.decoder(z)) / scale
        return (
            -0.5 * (residual**2).sum(1)
            - self.log_scale.sum()
            - 0.5 * x.shape[1] * math.log(2 * math.pi)
        )

    @staticmethod
    def kl(mu: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
        """``(n,)`` ``KL(q(z | x) || N(0, I))``."""
        return VAE.kl_per_dim(mu, log_var).sum(1)

    @staticmethod
    def kl_per_dim(mu: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
        """``(n, latent_dim)`` ``KL(q(z_j | x) || N(0, 1))`` of each dimension."""
        return 0.5 * (mu**2 + log_var.exp() - 1.0 - log_var)

    def _sample(
        self, x: torch.Tensor, generator: torch.Generator | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        mu, log_var = self.posterior(x)
        if generator is None:
            return mu, log_var, mu
        noise = torch.randn(mu.shape, generator=generator, dtype=mu.dtype)
        return mu, log_var, mu + (0.5 * log_var).exp() * noise

    def elbo(
        self,
        x: torch.Tensor,
        generator: torch.Generator | None = None,
        *,
        beta: float = 1.0,
    ) -> torch.Tensor:
        """``(n,)`` evidence lower bound with one reparameterised sample of ``z``
        (``generator`` None: ``z`` = the posterior mean, deterministic); ``beta``
        weighs the KL term (1: the ELBO itself)."""
        mu, log_var, z = self._sample(x, generator)
        return self.log_likelihood(x, z) - beta * self.kl(mu, log_var)

    def free_bits_loss(
        self,
        x: torch.Tensor,
        generator: torch.Generator | None = None,
        *,
        beta: float = 1.0,
        free_bits: float = 0.0,
    ) -> torch.Tensor:
        """Scalar training loss: the negative ELBO averaged over the ``n`` rows, each
        latent dimension's batch-mean KL floored at ``free_bits`` nats (Kingma et
        al., 2016, "Improved variational inference with inverse autoregressive
        flow"): a dimension is not pushed below that much information, so it
        cannot collapse onto the prior. ``free_bits=0`` is ``-elbo(...).mean()``."""
        if free_bits <= 0:  # the plain (beta-)ELBO, summed as elbo() sums it
            return -self.elbo(x, generator, beta=beta).mean()
        mu, log_var, z = self._sample(x, generator)
        kl = self.kl_per_dim(mu, log_var).mean(0).clamp(min=free_bits)
        return -self.log_likelihood(x, z).mean() + beta * kl.sum()
