"""Zero-cost proxies: scores of a child's untrained network from one batch, computed before it trains.

Two proxies from the literature, by name (:data:`PROXIES`):

- ``synflow`` (Tanaka et al. 2020; as a NAS proxy, Abdelfattah et al. 2021, "Zero-cost
  proxies for lightweight NAS"): ``sum over every convolution's weights of |θ ⊙ ∂R/∂θ|``
  where ``R`` is the sum of the network's outputs on an all-ones input (one image of the
  child's input size), every parameter replaced by its absolute value, in double precision.
  As in that paper's implementation, BatchNorm is removed (``bn=False``). The paper's
  networks are ReLU networks, which a positive input and positive weights keep entirely in
  their linear region; here ReLU6 would saturate at 6 and hard-swish is curved below 3, and
  the head's sigmoid gate saturates, so every activation (ReLU6, hard-swish, the head's ReLU
  and sigmoid) is replaced by the identity: the score is that of the network's linear paths,
  the polynomial in ``|θ|`` the paper's ReLU networks compute on such an input. Only the
  input's shape is taken from the batch.
- ``naswot`` (Mellor et al. 2021, "Neural architecture search without training"): the
  log-determinant of the kernel ``K[i, j] = N_A - hamming(c_i, c_j)`` of the binary
  activation codes ``c`` of the batch's images, the network in training mode (BatchNorm on
  the batch's statistics) as in the paper's code. A unit's bit is 1 where the input of its
  activation is positive: for ReLU6 (and the head's ReLU) the unit is on, for hard-swish
  (``x · relu6(x + 3) / 6``) its output is positive. ReLU6's cap and hard-swish's
  negative region are not coded; the head's sigmoid gate, which has no off state, is not
  coded either.

Both are scored on the child's own initial weights: the network :func:`search_space.build.build_model`
builds under ``torch.manual_seed(seed)``, as :func:`worker.training.evaluate` builds the network it
trains, before any inherited weights or a resumed checkpoint are loaded into it. The batch is
the first :data:`PROXY_BATCH` images of the training split in a permutation drawn from ``seed``
(whatever the recipe's batch size, so that scores compare across recipes).
The proxies run on networks of their own, under :func:`torch.random.fork_rng`: training is
not changed by them. A proxy that fails is ``None`` in the scores and the reason is logged;
it never fails the training. They depend on the genome, the seed and the split only, so a
halving child's later rung (which goes on from its checkpoint) scores the same figures again.

Cost (``benchmarks.bench_proxies``, one thread): synflow is one forward and backward pass of a
single image; NASWOT is the forward pass of :data:`PROXY_BATCH` images, nearly all of its time:
tens to hundreds of ms on networks of ×0.5–×4 of the base Flops, well under 1 % of a child's training.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import torch
from torch import nn

from search_space.build import build_model
from search_space.genome import Genome

if TYPE_CHECKING:
    from worker.tensor_data import TensorData

log = logging.getLogger(__name__)

PROXY_BATCH = 32
"""Images of the one batch NASWOT sees: its kernel is ``PROXY_BATCH`` × ``PROXY_BATCH`` (the forward pass of
these images is nearly all of its time)."""
SYNFLOW = "synflow"
NASWOT = "naswot"
CODED_ACTIVATIONS: tuple[type[nn.Module], ...] = (nn.ReLU6, nn.Hardswish, nn.ReLU)
"""The activations whose units give a bit of a NASWOT code."""
LINEARISED: tuple[type[nn.Module], ...] = (nn.BatchNorm2d, nn.ReLU6, nn.Hardswish, nn.ReLU, nn.Sigmoid)
"""The modules synflow's network replaces by the identity."""


class ProxyError(ValueError):
    """A proxy could not be scored (a non-finite score, a singular kernel): the reason."""


def initial_network(genome: Genome, seed: int) -> nn.Module:
    """The network ``genome`` starts training with under ``seed`` (NCHW; the global RNG left as it was)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build_model(genome, channels_last=False)


def proxy_batch(train: TensorData, seed: int, size: int = PROXY_BATCH) -> torch.Tensor:
    """The images of the one batch the proxies see: the first ``size`` of a ``seed`` permutation (NCHW)."""
    order = torch.randperm(len(train), generator=torch.Generator().manual_seed(seed))
    images, _ = train.batch(order[:size])
    return images.contiguous()


def _linearise(module: nn.Module) -> None:
    for name, child in module.named_children():
        if isinstance(child, LINEARISED):
            setattr(module, name, nn.Identity())
        else:
            _linearise(child)


def synflow(model: nn.Module, input_size: int) -> float:
    """The synflow score of ``model`` (changed: linearised, absolute, double): see the module's docstring."""
    _linearise(model)
    model.double()
    with torch.no_grad():
        for param in model.parameters():
            param.abs_()
    model.zero_grad(set_to_none=True)
    model(torch.ones(1, 3, input_size, input_size, dtype=torch.float64)).sum().backward()
    total = 0.0
    for layer in model.modules():
        if isinstance(layer, nn.Conv2d) and layer.weight.grad is not None:
            total += float((layer.weight.detach() * layer.weight.grad).abs().sum())
    if not math.isfinite(total):
        raise ProxyError(f"the score overflowed double precision ({total})")
    return total


def naswot(model: nn.Module, images: torch.Tensor) -> float:
    """The NASWOT score of ``model`` on ``images``: log |K| of the activation codes' kernel (see the module)."""
    n = images.shape[0]
    kernel = torch.zeros(n, n, dtype=torch.float64)

    def count(module: nn.Module, inputs: tuple[torch.Tensor, ...]) -> None:
        # codes c in {0, 1} as s = 2c - 1 in {-1, 1}: units agreeing minus units differing is s_i · s_j, so
        # N_A - hamming = (N_A + s_i · s_j) / 2; float32 sums of ±1 are exact below 2**24 units per activation
        signs = torch.where(inputs[0].reshape(n, -1) > 0, 1.0, -1.0).to(torch.float32)
        kernel.add_((signs @ signs.T).to(torch.float64).add_(signs.shape[1]).mul_(0.5))

    hooks = [m.register_forward_pre_hook(count) for m in model.modules() if isinstance(m, CODED_ACTIVATIONS)]
    try:
        model.train()
        with torch.no_grad():
            model(images)
    finally:
        for hook in hooks:
            hook.remove()
    sign, logdet = torch.linalg.slogdet(kernel)
    if not sign > 0 or not math.isfinite(float(logdet)):
        raise ProxyError(f"the kernel of {n} images' codes is singular (sign {float(sign):g}): two images share "
                         f"a code")
    return float(logdet)


Proxy = Callable[[Genome, "TensorData", int], float]


def _synflow(genome: Genome, train: TensorData, seed: int) -> float:
    return synflow(initial_network(genome, seed), genome.input_size)


def _naswot(genome: Genome, train: TensorData, seed: int) -> float:
    return naswot(initial_network(genome, seed), proxy_batch(train, seed))


PROXIES: dict[str, Proxy] = {SYNFLOW: _synflow, NASWOT: _naswot}
"""Every proxy by the name a candidate's ``proxies`` records it under."""


def timed_scores(genome: Genome, train: TensorData, seed: int) -> tuple[dict[str, float | None], dict[str, float]]:
    """:func:`score_proxies`, and each proxy's wall time in ms (a failed one's too)."""
    scores: dict[str, float | None] = {}
    ms: dict[str, float] = {}
    for name, proxy in PROXIES.items():
        start = time.perf_counter()
        try:
            scores[name] = proxy(genome, train, seed)
        except Exception as exc:  # a proxy never fails the training: its score is null and the reason logged
            scores[name] = None
            log.warning("proxy %s of %s failed: %s: %s", name, genome.canonical(), type(exc).__name__, exc)
        ms[name] = (time.perf_counter() - start) * 1e3
        if scores[name] is not None:
            log.info("proxy %s of %s: %.6g in %.1f ms", name, genome.canonical(), scores[name], ms[name])
    return scores, ms


def score_proxies(genome: Genome, train: TensorData, seed: int) -> dict[str, float | None]:
    """Every proxy of ``genome``'s untrained network (name → score; ``None`` where it failed, the reason logged).

    ``train`` is the child's training split and ``seed`` the recipe's seed. Each proxy's
    time is logged in ms.
    """
    return timed_scores(genome, train, seed)[0]
