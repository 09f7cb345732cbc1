import pytest
import torch

from skillgraph.policy.wkv import patchify, unpatchify, wkv_loop, wkv_naive, wkv_scan


def _inputs(b, length, d, key_scale=1.0, key_shift=0.0, decay_scale=1.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    w = torch.rand(b, length, d, generator=g) * decay_scale
    k = torch.randn(b, length, d, generator=g) * key_scale + key_shift
    v = torch.randn(b, length, d, generator=g)
    u = torch.rand(d, generator=g)
    return w, k, v, u


@pytest.mark.parametrize("length", [1, 2, 5, 48, 100])
def test_scan_equals_loop(length):
    w, k, v, u = _inputs(3, length, 7, seed=length)
    assert torch.allclose(wkv_scan(w, k, v, u), wkv_loop(w, k, v, u), atol=1e-5, rtol=0)


def test_scan_is_eq_wkv_as_printed():
    """Against the unstabilised formula in float64: n_0 = e^k0 v0, d_0 = e^k0, bonus e^u."""
    w, k, v, u = (t.double() for t in _inputs(2, 20, 4))
    ref = wkv_naive(w, k, v, u)
    assert torch.allclose(wkv_scan(w, k, v, u), ref, atol=1e-12)
    assert torch.allclose(ref[:, 0], v[:, 0])  # WKV_0 = v_0 with those initial states


@pytest.mark.parametrize("key_scale,key_shift,decay_scale", [(60, 100, 1), (30, -200, 40),
                                                              (5, 150, 1e-4)])
def test_scan_stable_where_naive_overflows(key_scale, key_shift, decay_scale):
    w, k, v, u = _inputs(2, 64, 5, key_scale, key_shift, decay_scale, seed=4)
    naive = wkv_naive(w, k, v, u)
    assert not torch.isfinite(naive).all()                    # e^k overflows float32
    fast, loop = wkv_scan(w, k, v, u), wkv_loop(w, k, v, u)
    assert torch.isfinite(fast).all()
    assert torch.allclose(fast, loop, atol=1e-5, rtol=0)
    exact = wkv_loop(*(t.double() for t in (w, k, v, u)))
    assert torch.allclose(fast.double(), exact, atol=1e-5)


def test_gradients_exact_and_finite():
    w, k, v, u = (t.double().requires_grad_() for t in _inputs(2, 11, 3))
    assert torch.autograd.gradcheck(wkv_scan, (w, k, v, u))
    w, k, v, u = _inputs(2, 40, 4, key_scale=50, key_shift=80, decay_scale=20)
    for t in (w, k, v, u):
        t.requires_grad_()
    wkv_scan(w, k, v, u).square().sum().backward()
    for t in (w, k, v, u):
        assert t.grad is not None and torch.isfinite(t.grad).all() and t.grad.abs().sum() > 0


def test_patch_tokens_raster_order_and_round_trip():
    x = torch.arange(2 * 3 * 4 * 6, dtype=torch.float32).reshape(2, 3, 4, 6)
    t = patchify(x, 2)
    assert t.shape == (2, 6, 3 * 2 * 2)
    assert torch.equal(t[0, 1, :4], x[0, 0, 0:2, 2:4].flatten())  # 2nd token: row 0, col 1
    assert torch.equal(unpatchify(t, 3, 4, 6, 2), x)
