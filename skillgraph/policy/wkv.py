"""The recurrent WKV of eq:wkv: a fast, numerically stable parallel scan and its reference loop.

The recurrence (per channel, over a sequence of tokens i = 0..L-1)::

    n_i = n_{i-1} * exp(-w_i) + e^{k_i} v_i        n_0 = e^{k_0} v_0
    d_i = d_{i-1} * exp(-w_i) + e^{k_i}            d_0 = e^{k_0}
    WKV_i = (n_i + e^u e^{k_i} v_i) / (d_i + e^u e^{k_i})

Choices where the paper is loose:

* Key weights are ``e^{k}`` as in RWKV (the paper writes ``k``): with raw keys ``d_i`` can be zero
  or negative and the ratio explodes; with ``e^{k}`` WKV_i is a convex combination of values.
* The decay at step i is the content-adaptive ``w_i`` of the token being read (eq:adm gives a
  decay per position and channel): the content of patch i decides how much of the past it keeps.
* As written in the paper, ``n_i`` already holds token i, so the bonus ``e^u`` is extra weight on
  the current token (its total weight is ``(1 + e^u) e^{k_i}``).

The fast scan is a parallel prefix scan (Hillis-Steele, ceil(log2 L) vectorised steps) over
the associative combination of segment states: a segment's state is ``e^m (n, d)`` plus the sum W
of its decays, and segment A followed by segment B gives ``state_A * exp(-W_B) + state_B``. Every
state is kept in log space with its own running maximum exponent ``m``, so no exponential ever
sees a positive argument: large keys or decays cannot overflow, and no (L x L) matrix is built.
The maxima are detached (any reference exponent gives the same value, so gradients flow through
``n`` and ``d`` exactly). WKV is also unchanged when one constant is added to all keys of a
channel; both evaluations first subtract each channel's largest key, so the exponents stay near 0
and float32 keeps its precision even for keys in the hundreds.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def _combine(a: tuple[Tensor, ...], b: tuple[Tensor, ...]) -> tuple[Tensor, ...]:
    """Segment A followed by segment B; a segment is (m, n, d, W) with state e^m * (n, d)."""
    ma, na, da, wa = a
    mb, nb, db, wb = b
    shifted = ma - wb                                  # A's state decayed across B (log scale)
    m = torch.maximum(shifted, mb).detach()
    ea, eb = torch.exp(shifted - m), torch.exp(mb - m)
    return m, na * ea + nb * eb, da * ea + db * eb, wa + wb


def wkv_scan(w: Tensor, k: Tensor, v: Tensor, u: Tensor) -> Tensor:
    """Evaluate eq:wkv over a sequence with a stable log-depth parallel scan; differentiable.

    Args:
        w: Decays, (B, L, D), >= 0 (the state is multiplied by ``exp(-w_i)`` at step i).
        k: Log key weights, (B, L, D).
        v: Values, (B, L, D).
        u: Bonus, (D,) or broadcastable to (B, L, D), in log units (``e^u`` multiplies the key).

    Returns:
        WKV, (B, L, D), same dtype as ``v``.

    """
    length = v.shape[1]
    k = k - k.detach().amax(dim=1, keepdim=True)
    # one token j as a segment: state e^{k_j} (v_j, 1), decay sum w_j
    state = (k.detach(), v * torch.exp(k - k.detach()), torch.exp(k - k.detach()), w)
    offset = 1
    while offset < length:
        earlier = tuple(t[:, :-offset] for t in state)
        later = tuple(t[:, offset:] for t in state)
        merged = _combine(earlier, later)
        state = tuple(torch.cat([t[:, :offset], mt], dim=1)
                      for t, mt in zip(state, merged, strict=True))
        offset *= 2
    m, n, d, _ = state                                 # inclusive states n_i, d_i (eq:wkv)
    bonus = torch.as_tensor(u, dtype=v.dtype, device=v.device) + k   # log of e^u e^{k_i}
    q = torch.maximum(m, bonus).detach()
    es, eb = torch.exp(m - q), torch.exp(bonus - q)
    return (n * es + v * eb) / (d * es + eb)


def wkv_loop(w: Tensor, k: Tensor, v: Tensor, u: Tensor) -> Tensor:
    """Evaluate eq:wkv with a plain Python loop, one token at a time, with a running max exponent.

    Same arguments and result as :func:`wkv_scan`; slow (L Python steps), used to test it.
    """
    b, length, dim = v.shape
    k = k - k.amax(dim=1, keepdim=True)
    u = torch.as_tensor(u, dtype=v.dtype, device=v.device).expand(b, dim)
    bonus = F.softplus(u)  # log(1 + e^u): n_i already holds token i
    num = v.new_zeros(b, dim)
    den = v.new_zeros(b, dim)
    m = v.new_full((b, dim), float("-inf"))
    outs = []
    for i in range(length):
        wi, ki, vi = w[:, i], k[:, i], v[:, i]
        md = m - wi                                   # log scale of n_{i-1} * exp(-w_i)
        q = torch.maximum(md, ki + bonus)
        a, c = torch.exp(md - q), torch.exp(ki + bonus - q)
        outs.append((a * num + c * vi) / (a * den + c))
        q2 = torch.maximum(md, ki)
        a2, c2 = torch.exp(md - q2), torch.exp(ki - q2)
        num, den, m = a2 * num + c2 * vi, a2 * den + c2, q2
    return torch.stack(outs, dim=1)


def wkv_naive(w: Tensor, k: Tensor, v: Tensor, u: Tensor) -> Tensor:
    """Eq:wkv exactly as printed (with ``e^k``), no stabilisation: overflows for large keys.

    For tests and documentation only.
    """
    b, length, dim = v.shape
    u = torch.as_tensor(u, dtype=v.dtype, device=v.device)
    n = d = None
    outs = []
    for i in range(length):
        ek = torch.exp(k[:, i])
        if n is None:
            n, d = ek * v[:, i], ek
        else:
            decay = torch.exp(-w[:, i])
            n, d = n * decay + ek * v[:, i], d * decay + ek
        outs.append((n + torch.exp(u) * ek * v[:, i]) / (d + torch.exp(u) * ek))
    return torch.stack(outs, dim=1)


def patchify(x: Tensor, p: int) -> Tensor:
    """(B, C, H, W) -> (B, L, C*p*p): tokens are p x p patches in raster order (row-major).

    A token's vector holds all C channels of all p*p pixels of its patch (channel-major), so the
    recurrence keeps one state per channel and per pixel offset inside the patch.
    """
    b, c, h, w = x.shape
    x = x.reshape(b, c, h // p, p, w // p, p).permute(0, 2, 4, 1, 3, 5)
    return x.reshape(b, (h // p) * (w // p), c * p * p)


def unpatchify(t: Tensor, c: int, h: int, w: int, p: int) -> Tensor:
    """Inverse of :func:`patchify`: (B, L, C*p*p) -> (B, C, H, W)."""
    b = t.shape[0]
    t = t.reshape(b, h // p, w // p, c, p, p).permute(0, 3, 1, 4, 2, 5)
    return t.reshape(b, c, h, w)
