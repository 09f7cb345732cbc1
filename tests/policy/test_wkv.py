import shutil

import pytest
import torch

import skillgraph.policy.wkv as wkv
from skillgraph.policy import wkv_ext
from skillgraph.policy.wkv import (
    patchify,
    unpatchify,
    wkv_logscan,
    wkv_loop,
    wkv_naive,
    wkv_scan,
    wkv_scan_torch,
)


@pytest.fixture(params=["kernel", "torch"], autouse=True)
def backend(request, monkeypatch):
    """Every test runs on the compiled kernel (where it builds) and on the pure-torch path.

    The kernel is built once per machine into torch's extension cache (a second or a few on a
    fresh one); later sessions only load it.
    """
    if request.param == "torch":
        monkeypatch.setattr(wkv_ext, "kernel", lambda: None)
    elif wkv_ext.kernel() is None:
        pytest.skip(f"WKV kernel: {wkv_ext.status}")
    return request.param


def _inputs(b, length, d, key_scale=1.0, key_shift=0.0, decay_scale=1.0, seed=0,
            value_scale=1.0, value_shift=0.0):
    g = torch.Generator().manual_seed(seed)
    w = torch.rand(b, length, d, generator=g) * decay_scale
    k = torch.randn(b, length, d, generator=g) * key_scale + key_shift
    v = torch.randn(b, length, d, generator=g) * value_scale + value_shift
    u = torch.rand(d, generator=g)
    return w, k, v, u


def _double(args):
    return tuple(t.double() for t in args)


def _grads(fn, args, gout):
    ts = [t.clone().requires_grad_() for t in args]
    return torch.autograd.grad((fn(*ts) * gout.to(ts[2].dtype)).sum(), ts)


@pytest.mark.parametrize("length", [1, 2, 5, 48, 100])
def test_scan_equals_loop(length):
    w, k, v, u = _inputs(3, length, 7, seed=length)
    assert torch.allclose(wkv_scan(w, k, v, u), wkv_loop(w, k, v, u), atol=1e-5, rtol=0)
    assert torch.allclose(wkv_logscan(w, k, v, u), wkv_loop(w, k, v, u), atol=1e-5, rtol=0)


@pytest.mark.parametrize("shape", [(3, 1, 5), (3, 2, 5), (2, 48, 256), (2, 47, 33), (1, 192, 64),
                                   (2, 97, 7)])
@pytest.mark.parametrize("decay_scale", [1.0, 5.0])
def test_fast_equals_loop_float32(shape, decay_scale):
    """Decays in [0, 1] (the model's sigmoid) and in [0, 5]; float32 in, float32 out."""
    args = _inputs(*shape, decay_scale=decay_scale, seed=sum(shape))
    fast = wkv_scan(*args)
    assert fast.dtype == torch.float32 and fast.shape == shape
    torch.testing.assert_close(fast, wkv_loop(*args), atol=1e-5, rtol=0)
    exact = wkv_loop(*_double(args))
    torch.testing.assert_close(fast.double(), exact, atol=5e-6, rtol=0)


def test_scan_is_eq_wkv_as_printed():
    """Against the unstabilised formula in float64: n_0 = e^k0 v0, d_0 = e^k0, bonus e^u."""
    w, k, v, u = (t.double() for t in _inputs(2, 20, 4))
    ref = wkv_naive(w, k, v, u)
    assert torch.allclose(wkv_scan(w, k, v, u), ref, atol=1e-12)
    assert torch.allclose(wkv_logscan(w, k, v, u), ref, atol=1e-12)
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


@pytest.mark.parametrize("shape", [(2, 1, 4), (2, 2, 4), (2, 48, 64), (3, 33, 16), (1, 192, 8)])
@pytest.mark.parametrize("decay_scale", [1.0, 5.0])
def test_gradients_match_loop(shape, decay_scale):
    args = _inputs(*shape, decay_scale=decay_scale, seed=7 + sum(shape))
    gout = torch.randn(shape, generator=torch.Generator().manual_seed(1))
    fast, loop = _grads(wkv_scan, args, gout), _grads(wkv_loop, args, gout)
    for name, f, lp, t in zip("wkvu", fast, loop, args, strict=True):
        assert f.dtype == torch.float32 and f.shape == t.shape
        torch.testing.assert_close(f, lp, atol=1e-4, rtol=1e-4, msg=f"d/d{name}")
    assert torch.equal(fast[0][:, 0], torch.zeros_like(fast[0][:, 0]))  # w_0 meets no state


@pytest.mark.parametrize("case", [{"key_scale": 300.0}, {"key_scale": 5.0, "key_shift": 300.0},
                                  {"key_scale": 5.0, "key_shift": -300.0},
                                  {"value_shift": 1e3}, {"value_shift": -1e3, "value_scale": 0.01},
                                  {"value_scale": 1e3}, {"decay_scale": 0.0},
                                  {"decay_scale": 1e3}, {"key_scale": 1e3}])
def test_extreme_inputs_finite_and_exact(case):
    """Keys in the hundreds, large value offsets and spreads, no decay, huge decays."""
    args = _inputs(2, 48, 16, seed=3, **case)
    exact = wkv_loop(*_double(args))
    fast = wkv_scan(*args)
    assert fast.dtype == torch.float32 and torch.isfinite(fast).all()
    scale = max(1.0, exact.abs().max().item())
    # float32 resolves the result to ~6e-8 * scale; the float32 closed form's exponents to
    # ~6e-8 * spread / 2 (<= 40), which moves a weighted mean by that fraction of the values' range
    assert (fast.double() - exact).abs().max() <= 4e-6 * scale
    gout = torch.randn(args[2].shape, generator=torch.Generator().manual_seed(2))
    for name, f, e in zip("wkvu", _grads(wkv_scan, args, gout), _grads(wkv_loop, _double(args),
                                                                         gout), strict=True):
        assert torch.isfinite(f).all(), name
        gscale = max(1.0, e.abs().max().item())
        assert (f.double() - e).abs().max() <= 1e-4 * gscale, name


def test_gradients_exact_and_finite():
    w, k, v, u = (t.double().requires_grad_() for t in _inputs(2, 11, 3))
    assert torch.autograd.gradcheck(wkv_scan, (w, k, v, u))
    w, k, v, u = (t.double().requires_grad_() for t in _inputs(2, 9, 3, key_scale=40,
                                                                 decay_scale=8))
    assert torch.autograd.gradcheck(wkv_scan, (w, k, v, u))   # the wide-spread float64 path
    w, k, v, u = _inputs(2, 40, 4, key_scale=50, key_shift=80, decay_scale=20)
    for t in (w, k, v, u):
        t.requires_grad_()
    wkv_scan(w, k, v, u).square().sum().backward()
    for t in (w, k, v, u):
        assert t.grad is not None and torch.isfinite(t.grad).all() and t.grad.abs().sum() > 0


def test_falls_back_to_logscan_only_beyond_float64_range(monkeypatch):
    calls = []
    real = wkv.wkv_logscan

    def spy(*a):
        calls.append(1)
        return real(*a)

    monkeypatch.setattr(wkv, "wkv_logscan", spy)
    wkv_scan(*_inputs(2, 48, 8))                      # the model's range: closed form
    wkv_scan(*_inputs(2, 48, 8, decay_scale=5.0))     # float64 closed form
    assert calls == []
    args = _inputs(2, 48, 8, key_scale=1e3)
    out = wkv_scan(*args)
    assert calls == [1]
    torch.testing.assert_close(out, wkv_loop(*args), atol=1e-5, rtol=0)


def test_dtypes_bonus_forms_and_inference_mode():
    args = _inputs(2, 10, 4)
    w, k, v, u = args
    assert wkv_scan(*_double(args)).dtype == torch.float64
    assert wkv_scan(w, k, v.half(), u).dtype == torch.float16
    y = wkv_scan(*args)
    torch.testing.assert_close(wkv_scan(w, k, v, 0.3), wkv_scan(w, k, v, torch.full((4,), 0.3)))
    torch.testing.assert_close(wkv_scan(w, k, v, u[None, None].expand(2, 10, 4)), y)
    with torch.inference_mode():
        torch.testing.assert_close(wkv_scan(*args), y, atol=0, rtol=0)
    u0 = torch.tensor(0.3, requires_grad=True)
    (du,) = torch.autograd.grad(wkv_scan(w, k, v, u0).sum(), u0)
    ref = torch.full((4,), 0.3, requires_grad=True)
    (dref,) = torch.autograd.grad(wkv_loop(w, k, v, ref).sum(), ref)
    assert du.shape == () and torch.allclose(du, dref.sum(), atol=1e-5)


def test_patch_tokens_raster_order_and_round_trip():
    x = torch.arange(2 * 3 * 4 * 6, dtype=torch.float32).reshape(2, 3, 4, 6)
    t = patchify(x, 2)
    assert t.shape == (2, 6, 3 * 2 * 2)
    assert torch.equal(t[0, 1, :4], x[0, 0, 0:2, 2:4].flatten())  # 2nd token: row 0, col 1
    assert torch.equal(unpatchify(t, 3, 4, 6, 2), x)


@pytest.mark.parametrize("case", [{}, {"decay_scale": 5.0}, {"key_scale": 1e3}])
def test_inference_form_is_wkv_scan_bit_for_bit(case, monkeypatch):
    """wkv_inference: wkv_scan's float32 arithmetic (4D tokens too); wider spreads go to it."""
    w, k, v, u = _inputs(2, 48, 12, seed=5, **case)
    shape = (2, 48, 3, 4)                           # (B, L, pixels in patch, C), u per channel
    args4 = (w.reshape(shape), k.reshape(shape), v.reshape(shape))
    u4 = u[:4]
    with torch.inference_mode():
        fast = wkv.wkv_inference(*args4, u4, torch.exp(u4))
        assert torch.equal(fast, wkv_scan(*args4, u4))
    wide = []
    monkeypatch.setattr(wkv, "wkv_scan", lambda *a: wide.append(1) or torch.zeros(()))
    with torch.inference_mode():
        wkv.wkv_inference(*args4, u4, torch.exp(u4))
    assert wide == ([] if not case else [1])


def test_gradients_of_the_values_alone():
    """With only v requiring a gradient the backward skips Q (dk, dw): the same dv."""
    w, k, v, u = _inputs(3, 48, 16, seed=9)
    gout = torch.randn(v.shape, generator=torch.Generator().manual_seed(3))
    vv = v.clone().requires_grad_()
    (dv,) = torch.autograd.grad((wkv_scan(w, k, vv, u) * gout).sum(), vv)
    full = _grads(wkv_scan, (w, k, v, u), gout)
    assert torch.equal(dv, full[2])


def test_kernel_builds_where_a_compiler_is_there(backend):
    from torch.utils.cpp_extension import is_ninja_available

    if backend == "torch":
        assert wkv.wkv_backend() == "torch"
        return
    if not (is_ninja_available() and shutil.which("c++")):
        pytest.skip("no ninja or c++")
    assert wkv_ext.kernel() is not None and wkv.wkv_backend() == "compiled kernel"


def test_kernel_and_torch_paths_agree(backend):
    """The two implementations of the same closed form, forward and every gradient."""
    args = _inputs(4, 48, 37, seed=11)
    gout = torch.randn(args[2].shape, generator=torch.Generator().manual_seed(4))
    torch.testing.assert_close(wkv_scan(*args), wkv_scan_torch(*args), atol=2e-6, rtol=0)
    for f, t in zip(_grads(wkv_scan, args, gout), _grads(wkv_scan_torch, args, gout),
                    strict=True):
        torch.testing.assert_close(f, t, atol=1e-5, rtol=1e-5)


def test_switch_and_failed_build_fall_back_to_torch(backend, monkeypatch, tmp_path):
    """SKILLGRAPH_WKV_EXT=0, or a build that fails: the pure-torch path, never an error."""
    if backend == "torch":
        return
    args = _inputs(2, 48, 8, seed=12)
    ref = wkv_scan_torch(*args)
    monkeypatch.setenv(wkv_ext.ENV_SWITCH, "0")
    assert wkv_ext.kernel() is None and wkv.wkv_backend() == "torch"
    assert torch.equal(wkv_scan(*args), ref)
    monkeypatch.delenv(wkv_ext.ENV_SWITCH)
    assert wkv_ext.kernel() is not None
    try:                                   # a fresh cache and a compiler that always fails
        wkv_ext.reset()
        monkeypatch.setenv("TORCH_EXTENSIONS_DIR", str(tmp_path))
        monkeypatch.setenv("CXX", "/bin/false")
        assert wkv_ext.kernel() is None and wkv_ext.status.startswith("unavailable")
        assert torch.equal(wkv_scan(*args), ref)
    finally:
        monkeypatch.undo()
        wkv_ext.reset()
    assert wkv_ext.kernel() is not None    # the cached build loads again
