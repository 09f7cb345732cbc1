"""The Adaptive Spike Neuron (eq:spike and the tau equation after it).

A leaky integrate-and-fire neuron run for T timesteps::

    V_t = H_{t-1} + X_t,   S_t = Theta(V_t - u_th),
    H_t = V_t exp(-dt / tau_t) (1 - S_t) + V_reset S_t,        H_0 = 0, dt = 1

``Theta`` is the Heaviside step in the forward pass (S is exactly 0 or 1) and a smooth surrogate
derivative in the backward pass (:class:`SpikeFunction`).

Choices where the paper is loose:

* Timesteps for a single frame: the frame's features are presented as a constant input current
  at every step (``X_t = F_k``, "direct encoding"), and the neuron's output ``A(F_k)`` is its
  firing rate ``mean_t S_t``, in {0, 1/T, ..., 1}.
* ``tau = E[C1x1(R(C1x1(F_k)))]``: the first 1x1 conv maps F_k to T * m channels, R reshapes them
  to T groups of m, the second 1x1 conv (shared over t) maps m -> m, and E averages over the
  channels. So tau is adaptive per timestep and per pixel (the paper: "a dynamically adjustable
  decay at each timestep"), shared by the channels. ``tau = tau_min + softplus(.)`` keeps it > 0.

At inference only the firing rate is needed: :func:`lif_rate` runs the same recurrence without
autograd, counting spikes in place of stacking them. The T steps themselves cannot be run in
parallel (whether a neuron fires at step t depends on whether it fired before), but T is small
(4) and each step is four in-place passes over the map.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from skillgraph.policy.layers import inference_path


class SpikeFunction(torch.autograd.Function):
    """Heaviside forward, surrogate-gradient backward.

    ``forward(x, alpha, kind)`` returns ``(x >= 0)`` as floats; ``backward`` multiplies the
    incoming gradient by the derivative of a smooth step of sharpness ``alpha``:
    ``sigmoid``: alpha * s(alpha x) (1 - s(alpha x)); ``atan``: alpha / 2 / (1 + (pi/2 alpha x)^2).
    """

    @staticmethod
    def forward(ctx, x: Tensor, alpha: float, kind: str) -> Tensor:
        ctx.save_for_backward(x)
        ctx.alpha, ctx.kind = alpha, kind
        return (x >= 0).to(x.dtype)

    @staticmethod
    def backward(ctx, grad: Tensor):
        (x,) = ctx.saved_tensors
        a = ctx.alpha
        if ctx.kind == "atan":
            d = (a / 2) / (1 + (math.pi / 2 * a * x) ** 2)
        else:
            s = torch.sigmoid(a * x)
            d = a * s * (1 - s)
        return grad * d, None, None


def spike(x: Tensor, alpha: float = 4.0, kind: str = "sigmoid") -> Tensor:
    """Heaviside step of ``x`` with a surrogate gradient; see :class:`SpikeFunction`."""
    return SpikeFunction.apply(x, alpha, kind)


def lif(current: Tensor, decay: Tensor, threshold: float = 1.0, reset: float = 0.0,
        alpha: float = 4.0, kind: str = "sigmoid", detach_reset: bool = False) -> Tensor:
    """Run eq:spike for T steps.

    Args:
        current: Input X_t, (T, ...).
        decay: ``exp(-dt/tau_t)``, broadcastable to ``current``, in (0, 1).
        threshold: u_th (membrane units).
        reset: V_reset (membrane units).
        alpha: Surrogate sharpness.
        kind: Surrogate ("sigmoid" or "atan").
        detach_reset: Stop gradients through the reset term (a common SNN stabiliser).

    Returns:
        Spikes S_t in {0, 1}, (T, ...).

    """
    h = torch.zeros_like(current[0])
    out = []
    for t in range(current.shape[0]):
        v = h + current[t]
        s = spike(v - threshold, alpha, kind)
        r = s.detach() if detach_reset else s
        h = v * decay[t] * (1 - r) + reset * r
        out.append(s)
    return torch.stack(out)


def lif_rate(current: Tensor, decay: Tensor, threshold: float = 1.0,
             reset: float = 0.0) -> Tensor:
    """Return the firing rate ``lif(current, decay, ...).mean(0)`` without autograd (inference).

    ``current`` (...) is the input at every one of the T = ``len(decay)`` steps (direct encoding)
    and ``decay`` (T, ...) broadcastable to it. The same values as :func:`lif`, bit for bit:
    ``v - u_th >= 0`` is ``v >= u_th`` in IEEE arithmetic; with S in {0, 1} the reset
    ``v - v S`` is exact (so ``(v - v S) d`` is the reference's ``v d (1 - S)``, zero or
    ``v d``), ``V_reset S`` is added only when V_reset != 0 (where it adds zero), and a sum of
    0/1 values is exact (``mean`` is the sum divided by T, as here). Five in-place passes a step
    over two working maps, the spikes written as floats by the comparison itself: on CPU that is
    about three times faster than allocating a bool mask and converting it every step.
    """
    steps = decay.shape[0]
    count = torch.ge(current, threshold, out=torch.empty_like(current))  # S_1 (V_1 = X)
    if steps == 1:
        return count
    v = torch.addcmul(current, current, count, value=-1)   # V_1 - V_1 S_1
    fired = torch.empty_like(current)
    for t in range(steps - 1):                 # H_t, then V_{t+1} = H_t + X and S_{t+1}
        if t:
            v.addcmul_(v, fired, value=-1)
        v.mul_(decay[t])
        if reset != 0.0:
            v.add_(fired if t else count, alpha=reset)
        v.add_(current)
        torch.ge(v, threshold, out=fired)
        count.add_(fired)
    return count.div_(steps)


class SpikeResult(NamedTuple):
    """Output of :class:`AdaptiveSpikeNeuron`.

    Attributes:
        rate: Firing rate mean_t S_t, (B, C, H, W), values in {0, 1/T, ..., 1}.
        spikes: S_t, (T, B, C, H, W), binary.
        tau: Adaptive time constant, (T, B, 1, H, W), timesteps.

    """

    rate: Tensor
    spikes: Tensor
    tau: Tensor


class AdaptiveSpikeNeuron(nn.Module):
    """A(F_k): LIF neurons whose decay tau is computed from the input (eq:spike).

    Args:
        channels: Channels of F_k (the paper's 4C).
        timesteps: T.
        tau_hidden: m, channels per timestep group of the tau network.
        threshold, reset, tau_min, alpha, surrogate, detach_reset: see :func:`lif`.

    """

    def __init__(self, channels: int, timesteps: int = 4, tau_hidden: int = 4,
                 threshold: float = 1.0, reset: float = 0.0, tau_min: float = 0.5,
                 alpha: float = 4.0, surrogate: str = "sigmoid", detach_reset: bool = False):
        super().__init__()
        self.timesteps, self.tau_hidden = timesteps, tau_hidden
        self.threshold, self.reset, self.tau_min = threshold, reset, tau_min
        self.alpha, self.surrogate, self.detach_reset = alpha, surrogate, detach_reset
        self.tau_in = nn.Conv2d(channels, timesteps * tau_hidden, 1)
        self.tau_mix = nn.Conv2d(tau_hidden, tau_hidden, 1)

    def time_constant(self, x: Tensor) -> Tensor:
        """Tau for input ``x`` (B, C, H, W): (T, B, 1, H, W), in timesteps, > tau_min."""
        b, _, h, w = x.shape
        z = self.tau_in(x).reshape(b * self.timesteps, self.tau_hidden, h, w)   # R(.)
        z = self.tau_mix(z).mean(dim=1, keepdim=True)                           # E over channels
        z = z.reshape(b, self.timesteps, 1, h, w).transpose(0, 1)
        return self.tau_min + F.softplus(z)

    def rate(self, x: Tensor) -> Tensor:
        """A(F_k), the firing rate (B, C, H, W): ``forward(x).rate``, faster at inference."""
        if not inference_path(self):
            return self(x).rate
        decay = torch.exp(-1.0 / self.time_constant(x))
        return lif_rate(x, decay, self.threshold, self.reset)

    def forward(self, x: Tensor) -> SpikeResult:
        tau = self.time_constant(x)
        current = x.unsqueeze(0).expand(self.timesteps, *x.shape)
        spikes = lif(current, torch.exp(-1.0 / tau), self.threshold, self.reset, self.alpha,
                     self.surrogate, self.detach_reset)
        return SpikeResult(spikes.mean(dim=0), spikes, tau)
