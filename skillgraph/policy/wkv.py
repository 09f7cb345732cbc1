"""The recurrent WKV of eq:wkv: a fast closed form, a log-space scan, and the reference loop.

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

Fast path, :func:`wkv_scan` (a closed form with cumulative decays). With ``S_i = w_0 + ... + w_i``
token j reaches step i with weight ``e^{k_j} exp(-(S_i - S_j)) = exp(-S_i) exp(a_j)``,
``a_j = k_j + S_j`` (w_0 cancels). The common factor ``exp(-S_i)`` cancels in the ratio, so with
``E_j = exp(a_j - r)`` for any per-channel constant r::

    WKV_i = (cumsum(E v)_i + e^u E_i v_i) / (cumsum(E)_i + e^u E_i)

That is a handful of vectorised tensor operations and no (L x L) matrix: forward, the cumulative
sums of w, E v and E and one exp; backward (a custom autograd function with the analytic
gradient), the reversed cumulative sums of ``g / Z`` and ``g y / Z`` (Z the denominator), and the
decays' gradient in closed form from the forward's sums. Why it is stable:

* r is the mid-range of ``a`` over the sequence, per channel, so every exponent lies in
  ``[-spread/2, spread/2]`` (``spread = max a - min a``). The float32 path is taken only while the
  spread is at most 80: no exponential, sum or reciprocal (the backward's ``1/Z``) can overflow
  or leave the normal range. Its exponents are rounded to about ``eps * spread / 2``, which
  moves a WKV by at most that fraction of its values' range (2.4e-6 at a spread of 80, about
  1e-6 at the 30 to 50 of a trained model). A larger spread (long sequences, big decays or keys)
  runs the same formula in float64 (up to 1200: e^600 is still far inside its range), and beyond
  that the log-space scan below (in float64), which has no range limit. Keys are first shifted by
  their per-channel maximum, so a large common key offset costs no precision (WKV is unchanged by
  it).
* The values are centred on their per-channel mean c before the sums (``WKV(v) = WKV(v - c) + c``
  because the weights sum to one), so a large offset in v costs no precision in the sums, and the
  backward's differences ``v_j - WKV_i`` are formed from small numbers. c is a constant to
  autograd; that gives the exact gradient, for the same reason.
* No log of v is taken, so signed values need no shift; the denominator is a sum of positive
  terms.

:func:`wkv_logscan` is the previous fast path, kept as the range-free fallback: a parallel prefix
scan (Hillis-Steele, ceil(log2 L) vectorised steps) over the associative combination of segment
states: a segment's state is ``e^m (n, d)`` plus the sum W of its decays, and segment A followed by
segment B gives ``state_A * exp(-W_B) + state_B``. Every state is kept in log space with its own
running maximum exponent ``m``, so no exponential ever sees a positive argument. The maxima are
detached (any reference exponent gives the same value, so gradients flow through ``n`` and ``d``
exactly). :func:`wkv_loop` is the reference, one token at a time.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from skillgraph.policy import wkv_ext

# Largest exponent spread (max a - min a over a channel's sequence) run in float32 / float64:
# the mid-range reference keeps exponents within +-spread/2 (float32 is normal down to e^-87.3
# and finite up to e^88.7; float64 to e^-708 / e^709), leaving room for the sums over L tokens
# and the reciprocals of the backward.
F32_MAX_SPREAD = 80.0
F64_MAX_SPREAD = 1200.0


def _exponents(w: Tensor, k: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Return ``a = k - max(k) + cumsum(w)`` (B, L, D) and its per-channel min and max."""
    k = k - k.amax(dim=1, keepdim=True)
    a = torch.cumsum(w, dim=1).add_(k)
    return a, a.amin(dim=1, keepdim=True), a.amax(dim=1, keepdim=True)  # (aminmax is slower)


def _closed_form(a: Tensor, mid: Tensor, v: Tensor, b: Tensor) -> tuple[Tensor, ...]:
    """WKV from exponents ``a`` (overwritten) with reference ``mid``; ``b = e^u``.

    Returns the WKV and what the backward needs: (y, yc, e, vc, sums, z, be).
    """
    c = v.mean(dim=1, keepdim=True)
    vc = v - c
    buf = torch.empty((2, *v.shape), dtype=v.dtype, device=v.device)
    e = torch.exp(a.sub_(mid), out=buf[1])          # E_j
    torch.mul(e, vc, out=buf[0])                     # E_j v_j
    be = e * b                                       # bonus weight of the current token
    sums = buf.cumsum(dim=2)                         # N_i, D_i: sums over j <= i
    z = sums[1] + be                                 # denominator Z_i
    yc = torch.addcmul(sums[0], be, vc).div_(z)
    return yc + c, yc, e, vc, sums, z, be


def _reverse_cumsum(x: Tensor, dim: int) -> Tensor:
    return x.flip(dim).cumsum(dim).flip(dim)


class _ClosedFormWKV(torch.autograd.Function):
    """The closed form with its analytic backward; inputs already in the compute dtype."""

    @staticmethod
    def forward(ctx, w, k, v, u, a, mid):  # noqa: D102 - see wkv_scan
        y, yc, e, vc, sums, z, be = _closed_form(a, mid, v, torch.exp(u))
        ctx.save_for_backward(yc, e, vc, sums, z, be)
        ctx.u_shape = u.shape
        return y

    @staticmethod
    def backward(ctx, g):  # noqa: D102
        # y_i = P_i / Z_i with P_i = N_i + b E_i v_i, Z_i = D_i + b E_i, N_i = sum_{j<=i} E_j v_j
        # and D_i = sum_{j<=i} E_j (v centred; the WKV and its gradient do not see the shift).
        yc, e, vc, sums, z, be = ctx.saved_tensors
        need_w, need_k, need_v, need_u = ctx.needs_input_grad[:4]
        if not (need_w or need_k):                          # Q is only needed for dk and dw
            gp = torch.div(g, z)
            r, q = _reverse_cumsum(gp, 1), None
        else:
            buf = torch.empty((2, *g.shape), dtype=e.dtype, device=e.device)
            gp = torch.div(g, z, out=buf[0])                # dL/dP_i
            torch.mul(gp, yc, out=buf[1])                   # -dL/dZ_i
            r, q = _reverse_cumsum(buf, 2)                  # R_j, Q_j: sums over i >= j
        bgp = be * gp
        dw = dk = dv = du = None
        if need_v:
            dv = torch.addcmul(bgp, e, r)                   # E_j (R_j + b gp_j)
        if need_k or need_u:
            f = bgp * (vc - yc)                             # dL/du per element
            if need_k:                                      # dL/dk_j = dL/da_j
                dk = torch.addcmul(f, e, torch.addcmul(q, vc, r, value=-1), value=-1)
            if need_u:
                du = f.sum() if len(ctx.u_shape) == 0 else f.sum_to_size(ctx.u_shape)
        if need_w:
            # a_j holds w_t for every t <= j, so dL/dw_t = sum_{j>=t} dL/da_j; summed in closed
            # form (N_i - y_i D_i = -b E_i (v_i - y_i) cancels the bonus terms) this is
            # dL/dw_t = D_{t-1} Q_t - N_{t-1} R_t, and 0 for t = 0 (w_0 meets no earlier state).
            n, d = sums
            dw = torch.empty_like(e)
            dw[:, 0] = 0
            torch.mul(d[:, :-1], q[:, 1:], out=dw[:, 1:])
            dw[:, 1:].addcmul_(n[:, :-1], r[:, 1:], value=-1)
        return dw, dk, dv, du, None, None


def wkv_scan(w: Tensor, k: Tensor, v: Tensor, u: Tensor | float) -> Tensor:
    """Evaluate eq:wkv over a sequence with the closed form (see the module); differentiable.

    Runs the compiled kernel of :mod:`skillgraph.policy.wkv_ext` on CPU tensors where it can be
    had (the same closed form, range limits and backward in one pass per block of channels),
    else :func:`wkv_scan_torch`, the pure-torch closed form.

    Args:
        w: Decays, (B, L, D), >= 0 (the state is multiplied by ``exp(-w_i)`` at step i).
        k: Log key weights, (B, L, D).
        v: Values, (B, L, D).
        u: Bonus, (D,) or broadcastable to (B, L, D), in log units (``e^u`` multiplies the key).

    Returns:
        WKV, (B, L, D), same dtype as ``v``.

    """
    if v.shape[1] == 0:
        return v.clone()
    kern = wkv_ext.kernel() if v.device.type == "cpu" else None
    if kern is not None and v.dim() >= 3 and w.shape == k.shape == v.shape:
        return _kernel_scan(kern, w, k, v, u)
    return wkv_scan_torch(w, k, v, u)


def wkv_backend() -> str:
    """Which implementation :func:`wkv_scan` runs on CPU: ``"compiled kernel"`` or ``"torch"``."""
    return "compiled kernel" if wkv_ext.kernel() is not None else "torch"


def wkv_scan_torch(w: Tensor, k: Tensor, v: Tensor, u: Tensor | float) -> Tensor:
    """:func:`wkv_scan` in pure torch (the reference fast path and the kernel's fallback)."""
    if v.shape[1] == 0:
        return v.clone()
    dtype = v.dtype if v.dtype in (torch.float32, torch.float64) else torch.float32
    u = torch.as_tensor(u, device=v.device)
    with torch.no_grad():
        a, lo, hi = _exponents(w.to(dtype), k.to(dtype))
        spread = float((hi - lo).max())
    if not spread <= F64_MAX_SPREAD:                    # also catches NaN
        wide = torch.float64                            # exponents of that size need its bits
        return wkv_logscan(w.to(wide), k.to(wide), v.to(wide), u.to(wide)).to(v.dtype)
    if dtype == torch.float32 and spread > F32_MAX_SPREAD:
        dtype = torch.float64
        with torch.no_grad():
            a, lo, hi = _exponents(w.to(dtype), k.to(dtype))
    mid = (lo + hi).mul_(0.5)
    args = (w.to(dtype), k.to(dtype), v.to(dtype), u.to(dtype))
    if torch.is_grad_enabled() and any(t.requires_grad for t in args):
        y = _ClosedFormWKV.apply(*args, a, mid)
    else:
        y = _closed_form(a, mid, args[2], torch.exp(args[3]))[0]
    return y.to(v.dtype)


# ------------------------------------------------------------------------- the compiled kernel
def _trailing_bonus(u: Tensor, shape: torch.Size) -> tuple[Tensor, bool]:
    """``u`` in the kernel's layout for tokens ``shape`` (B, L, ...): (F,) or (B, L, F).

    Returns the tensor and whether it is the full (B, L, F) form (u varies over B or L).
    Leading size-1 dims are dropped first; expand and reshape are differentiable, so autograd
    sums the kernel's gradient back to u's own shape.
    """
    while u.dim() > len(shape) - 2 and u.shape[0] == 1:
        u = u[0]
    if u.dim() <= len(shape) - 2:
        return u.expand(shape[2:]).reshape(-1), False
    return u.expand(shape).reshape(shape[0], shape[1], -1), True


def _kernel_forward(kern, w: Tensor, k: Tensor, v: Tensor, bonus: Tensor, full: bool,
                    limit: float, save: bool, save_sums: bool = True) -> list | None:
    """Run the kernel on (B, L, F) data; None when a channel's spread exceeds ``limit``.

    ``save``: keep what the backward needs (E, D, the centred WKV, the centres; and N, needed
    only for the decays' gradient, if ``save_sums``).
    """
    b, length, f = v.shape
    w, k, v, bonus = (t.detach().contiguous() for t in (w, k, v, bonus))
    y = torch.empty_like(v)
    saved = [None] * 5
    if save:
        e, *rest = torch.empty((3 + save_sums, b, length, f), dtype=v.dtype)
        saved = [e, *rest] if save_sums else [e, None, *rest]
        saved.append(torch.empty((b, 1, f), dtype=v.dtype))
    ptrs = [0 if t is None else t.data_ptr() for t in saved]
    rc = kern.forward[v.dtype](b, length, f, w.data_ptr(), k.data_ptr(), v.data_ptr(),
                               bonus.data_ptr(), int(full), limit, y.data_ptr(), *ptrs)
    if rc:
        return None
    return [y, *saved, v, bonus, full]


class _KernelWKV(torch.autograd.Function):
    """The kernel's forward (run by the caller, passed in ``out``) with the kernel's backward."""

    @staticmethod
    def forward(ctx, w, k, v, u, out, kern):  # noqa: D102 - see wkv_scan
        y, e, n, d, yc, c, vd, bonus, full = out
        ctx.save_for_backward(e, n, d, yc, c, vd, bonus)
        ctx.full, ctx.kern = full, kern
        return y

    @staticmethod
    def backward(ctx, g):  # noqa: D102
        e, n, d, yc, c, vd, bonus = ctx.saved_tensors    # n is None unless w needs a gradient
        b, length, f = e.shape
        need_w, need_k, need_v, need_u = ctx.needs_input_grad[:4]
        g = g.to(e.dtype).contiguous()
        dw, dk, dv = (torch.empty_like(e) if need else None for need in (need_w, need_k, need_v))
        du = (torch.empty((b, length if ctx.full else 1, f), dtype=e.dtype)
              if need_u else None)
        ptrs = [0 if t is None else t.data_ptr() for t in (dw, dk, dv, du)]
        ctx.kern.backward[e.dtype](b, length, f, g.data_ptr(), e.data_ptr(),
                                   0 if n is None else n.data_ptr(),
                                   d.data_ptr(), yc.data_ptr(), vd.data_ptr(), c.data_ptr(),
                                   bonus.data_ptr(), int(ctx.full), *ptrs)
        if du is not None:
            du = du if ctx.full else du.sum(dim=(0, 1))
        return dw, dk, dv, du, None, None


def _kernel_scan(kern, w: Tensor, k: Tensor, v: Tensor, u: Tensor | float) -> Tensor:
    """:func:`wkv_scan` through the kernel: float32, then float64, then the log-space scan."""
    shape = v.shape
    dtype = v.dtype if v.dtype in (torch.float32, torch.float64) else torch.float32
    u = torch.as_tensor(u, device=v.device)
    flat = (shape[0], shape[1], -1)
    tries = [(dtype, F32_MAX_SPREAD if dtype == torch.float32 else F64_MAX_SPREAD)]
    if dtype == torch.float32:
        tries.append((torch.float64, F64_MAX_SPREAD))
    for dt, limit in tries:
        args = (w.to(dt).reshape(flat), k.to(dt).reshape(flat), v.to(dt).reshape(flat))
        ud = u.to(dt)
        grad = torch.is_grad_enabled() and (ud.requires_grad or any(t.requires_grad
                                                                     for t in args))
        with torch.no_grad():
            bonus, full = _trailing_bonus(torch.exp(ud), shape)
            out = _kernel_forward(kern, *args, bonus, full, limit, grad, args[0].requires_grad)
        if out is None:
            continue
        if grad:
            y = _KernelWKV.apply(*args, _trailing_bonus(ud, shape)[0], out, kern)
        else:
            y = out[0]
        return y.reshape(shape).to(v.dtype)
    wide = torch.float64
    return wkv_logscan(w.to(wide), k.to(wide), v.to(wide), u.to(wide)).to(v.dtype)


def wkv_inference(w: Tensor, k: Tensor, v: Tensor, u: Tensor, bonus: Tensor) -> Tensor:
    """:func:`wkv_scan` for float32 inference (no autograd), ``bonus = e^u`` computed once.

    The same arithmetic as :func:`wkv_scan` on the same float32 inputs (so the same values, bit
    for bit: the compiled kernel where :func:`wkv_scan` runs it, else its pure-torch closed
    form), without its dtype and autograd dispatch; a spread beyond the float32 range goes to
    :func:`wkv_scan` (float64 or the log-space scan) as there. Inputs: (B, L, ...) with the
    tokens on dim 1; ``u`` and ``bonus`` broadcast against the trailing dims.
    """
    kern = wkv_ext.kernel() if v.device.type == "cpu" else None
    if kern is not None and v.dtype == torch.float32 and w.shape == k.shape == v.shape:
        if v.shape[1] == 0:
            return v.clone()
        shape = v.shape
        flat = (shape[0], shape[1], -1)
        b, full = _trailing_bonus(bonus, shape)
        out = _kernel_forward(kern, w.reshape(flat), k.reshape(flat), v.reshape(flat), b, full,
                              F32_MAX_SPREAD, False)
        return wkv_scan(w, k, v, u) if out is None else out[0].reshape(shape)
    a, lo, hi = _exponents(w, k)
    if not float((hi - lo).max()) <= F32_MAX_SPREAD or v.dtype != torch.float32:
        return wkv_scan(w, k, v, u)
    return _closed_form(a, (lo + hi).mul_(0.5), v, bonus)[0]


def _combine(a: tuple[Tensor, ...], b: tuple[Tensor, ...]) -> tuple[Tensor, ...]:
    """Segment A followed by segment B; a segment is (m, n, d, W) with state e^m * (n, d)."""
    ma, na, da, wa = a
    mb, nb, db, wb = b
    shifted = ma - wb                                  # A's state decayed across B (log scale)
    m = torch.maximum(shifted, mb).detach()
    ea, eb = torch.exp(shifted - m), torch.exp(mb - m)
    return m, na * ea + nb * eb, da * ea + db * eb, wa + wb


def wkv_logscan(w: Tensor, k: Tensor, v: Tensor, u: Tensor) -> Tensor:
    """Evaluate eq:wkv with a stable log-depth parallel scan in log space; differentiable.

    Same arguments and result as :func:`wkv_scan`; no limit on the range of keys or decays, but
    several times slower at the model's sizes. :func:`wkv_scan` falls back to it for exponent
    spreads that even float64 cannot hold.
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
