"""A compiled kernel for :func:`skillgraph.policy.wkv.wkv_scan`'s closed form, built on first use.

The same closed form as the pure-torch path of :mod:`skillgraph.policy.wkv` (exponents
``a_j = k_j - max k + S_j`` with the mid-range reference, values centred on their mean, the
same float32 / float64 range limits and the same analytic backward), but one pass over the
tokens per block of channels with the running sums in registers and L1 instead of a dozen
tensor operations, cumulative sums and flips: the forward and the backward each touch every
element once or twice. Sums run in float64 as torch's CPU cumsum does; the exponential is a
vectorisable polynomial (Cephes ``expf``, ~1 ulp) for float32 and ``std::exp`` for float64.

The source is plain C++ (no torch headers, so it compiles in about a second or two): it is
built with :func:`torch.utils.cpp_extension.load` into torch's extension cache
(``$TORCH_EXTENSIONS_DIR`` or ``~/.cache/torch_extensions``), under a name that hashes the source
and the torch version, so it is compiled once per machine and later processes only load it
(ninja finds it up to date). It is called through ctypes with the tensors' data pointers.

Falling back: when ``SKILLGRAPH_WKV_EXT=0`` is set, when ninja or a C++ compiler is missing, or
when the build or the load fails for any reason, :func:`kernel` returns None (once per process,
the reason is in :data:`status`, logged at debug level) and :func:`~skillgraph.policy.wkv.wkv_scan`
runs its pure-torch closed form: never an error for the user.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import threading
from pathlib import Path

import torch

log = logging.getLogger(__name__)

ENV_SWITCH = "SKILLGRAPH_WKV_EXT"

SOURCE = r"""
#include <cmath>
#include <cstdint>
#include <cstring>

namespace {

// 32 bytes of channels a step (8 float32 or 4 float64) in GCC/Clang vector types: one AVX2
// register where compiled with -mavx2, two SSE registers otherwise; the recurrence's state lives
// in registers. Running sums are compensated (Kahan), about as exact as summing in float64.
typedef float f8 __attribute__((vector_size(32)));
typedef double d4 __attribute__((vector_size(32)));
typedef int32_t i8 __attribute__((vector_size(32)));

template <typename T> struct Lanes;
template <> struct Lanes<float> { typedef f8 V; static constexpr int N = 8; };
template <> struct Lanes<double> { typedef d4 V; static constexpr int N = 4; };

// Load / store `cnt` (<= N) channels; the missing lanes read as 0.
template <typename T, typename V = typename Lanes<T>::V>
inline V load(const T* p, int cnt) {
  constexpr int N = Lanes<T>::N;
  V x;
  if (cnt == N) {
    std::memcpy(&x, p, sizeof x);
  } else {
    T tmp[N] = {};
    std::memcpy(tmp, p, cnt * sizeof(T));
    std::memcpy(&x, tmp, sizeof x);
  }
  return x;
}

template <typename T, typename V>
inline void store(T* p, V x, int cnt) {
  constexpr int N = Lanes<T>::N;
  if (cnt == N) {
    std::memcpy(p, &x, sizeof x);
  } else {
    T tmp[N];
    std::memcpy(tmp, &x, sizeof x);
    std::memcpy(p, tmp, cnt * sizeof(T));
  }
}

template <typename V> inline V splat(double x) {
  V v = {};
  return v + static_cast<decltype(v[0] + 0)>(x);
}

// s += x with compensation c (Kahan): the rounding error of each step is carried to the next.
template <typename V> inline void add(V& s, V& c, V x) {
  const V y = x - c;
  const V t = s + y;
  c = (t - s) - y;
  s = t;
}

// Cephes expf on eight lanes (~1 ulp); the arguments here lie within +-40.
inline f8 vexp(f8 x) {
  const f8 lo = splat<f8>(-87.0), hi = splat<f8>(88.0);
  x = x < lo ? lo : x;
  x = x > hi ? hi : x;
  const f8 magic = splat<f8>(12582912.0);
  const f8 n = (x * splat<f8>(1.44269504088896341) + magic) - magic;   // round(x / ln 2)
  f8 r = x - n * splat<f8>(0.693359375);
  r = r + n * splat<f8>(2.12194440e-4);
  f8 p = splat<f8>(1.9875691500e-4);
  p = p * r + splat<f8>(1.3981999507e-3);
  p = p * r + splat<f8>(8.3334519073e-3);
  p = p * r + splat<f8>(4.1665795894e-2);
  p = p * r + splat<f8>(1.6666665459e-1);
  p = p * r + splat<f8>(5.0000001201e-1);
  p = p * (r * r) + r + splat<f8>(1.0);
  const i8 bits = (__builtin_convertvector(n, i8) + 127) << 23;
  return p * reinterpret_cast<const f8&>(bits);
}

inline d4 vexp(d4 x) {
  for (int j = 0; j < 4; ++j) x[j] = std::exp(x[j]);
  return x;
}

// Forward over (B, L, D) contiguous w, k, v; bonus e^u: (D,) (full == 0) or (B, L, D).
// Returns 1 (and stops) if a channel's exponent spread exceeds `limit` or is not finite.
template <typename T, bool SAVE>
int forward(int64_t B, int64_t L, int64_t D, const T* w, const T* k, const T* v,
            const T* bonus, int full, double limit, T* y, T* es, T* ns, T* ds, T* ycs, T* cs) {
  typedef typename Lanes<T>::V V;
  constexpr int N = Lanes<T>::N;
  const V zero = splat<V>(0.0);
  for (int64_t b = 0; b < B; ++b) {
    for (int64_t d0 = 0; d0 < D; d0 += N) {
      const int cnt = D - d0 < N ? static_cast<int>(D - d0) : N;
      const int64_t base = b * L * D + d0;
      // pass 1: key maximum, value mean, decay sums S_i (kept in y for pass 2), exponent range
      V kmax = load(k + base, cnt), vs = zero, s = zero, sc = zero;
      V lo = splat<V>(INFINITY), hi = splat<V>(-INFINITY), bad = zero;
      for (int64_t i = 0; i < L; ++i) {
        const int64_t o = base + i * D;
        const V kr = load(k + o, cnt);
        kmax = kr > kmax ? kr : kmax;
        vs += load(v + o, cnt);
        add(s, sc, load(w + o, cnt));
        store(y + o, s, cnt);
        const V a = s + kr;                  // the exponent before the key shift
        lo = a < lo ? a : lo;
        hi = a > hi ? a : hi;
        bad += a - a;                        // NaN once any exponent is NaN or infinite
      }
      const V spread = hi - lo;
      for (int j = 0; j < cnt; ++j)
        if (!(spread[j] <= limit) || bad[j] != 0) return 1;
      const V mid = (lo + hi) * static_cast<T>(0.5) - kmax;   // reference for S + (k - kmax)
      const V c = vs / static_cast<T>(L);   // any centre will do (WKV(v) = WKV(v - c) + c)
      if (SAVE) store(cs + b * D + d0, c, cnt);
      // pass 2: E_i = exp(a_i - mid), the running sums and the WKV
      V n = zero, nc = zero, dn = zero, dc = zero;
      V bv = load(bonus + d0, cnt);
      for (int64_t i = 0; i < L; ++i) {
        const int64_t o = base + i * D;
        if (full) bv = load(bonus + o, cnt);
        const V a = load(y + o, cnt) + (load(k + o, cnt) - kmax);
        const V e = vexp(a - mid);
        const V vc = load(v + o, cnt) - c;
        add(n, nc, e * vc);
        add(dn, dc, e);
        const V be = bv * e;
        const V yc = (n + be * vc) / (dn + be);
        store(y + o, yc + c, cnt);
        if (SAVE) {
          store(es + o, e, cnt);
          if (ns) store(ns + o, n, cnt);
          store(ds + o, dn, cnt);
          store(ycs + o, yc, cnt);
        }
      }
    }
  }
  return 0;
}

// Backward: y_i = P_i / Z_i, P_i = N_i + b E_i vc_i, Z_i = D_i + b E_i (see wkv.py). With the
// reversed sums R_j = sum_{i>=j} g_i / Z_i and Q_j = sum_{i>=j} g_i yc_i / Z_i:
// dv_j = E_j (R_j + b g_j / Z_j), du_j = b E_j g_j / Z_j (vc_j - yc_j),
// dk_j = du_j + E_j (vc_j R_j - Q_j), dw_j = D_{j-1} Q_j - N_{j-1} R_j (dw_0 = 0).
// du: (B, 1, D) summed over the tokens when full == 0, else (B, L, D).
template <typename T>
void backward(int64_t B, int64_t L, int64_t D, const T* g, const T* es, const T* ns,
              const T* ds, const T* ycs, const T* v, const T* cs, const T* bonus, int full,
              T* dw, T* dk, T* dv, T* du) {
  typedef typename Lanes<T>::V V;
  constexpr int N = Lanes<T>::N;
  const V zero = splat<V>(0.0);
  const bool need_q = dw || dk, need_f = dk || du;
  for (int64_t b = 0; b < B; ++b) {
    for (int64_t d0 = 0; d0 < D; d0 += N) {
      const int cnt = D - d0 < N ? static_cast<int>(D - d0) : N;
      const int64_t base = b * L * D + d0;
      const V c = load(cs + b * D + d0, cnt);
      V r = zero, rc = zero, q = zero, qc = zero, fu = zero, fc = zero;
      V bv = load(bonus + d0, cnt);
      for (int64_t i = L - 1; i >= 0; --i) {
        const int64_t o = base + i * D;
        if (full) bv = load(bonus + o, cnt);
        const V e = load(es + o, cnt);
        const V be = bv * e;
        const V gp = load(g + o, cnt) / (load(ds + o, cnt) + be);
        const V yc = load(ycs + o, cnt);
        add(r, rc, gp);
        if (need_q) add(q, qc, gp * yc);
        const V bgp = be * gp;
        if (dv) store(dv + o, bgp + e * r, cnt);
        if (need_f) {
          const V vc = load(v + o, cnt) - c;
          const V f = bgp * (vc - yc);
          if (du) {
            if (full) store(du + o, f, cnt);
            else add(fu, fc, f);
          }
          if (dk) store(dk + o, f + e * (vc * r - q), cnt);
        }
        if (dw) {
          const V dwi = i == 0 ? zero : load(ds + o - D, cnt) * q - load(ns + o - D, cnt) * r;
          store(dw + o, dwi, cnt);
        }
      }
      if (du && !full) store(du + b * D + d0, fu, cnt);
    }
  }
}

}  // namespace

extern "C" {

int sg_wkv_forward_f32(int64_t B, int64_t L, int64_t D, const float* w, const float* k,
                       const float* v, const float* bonus, int full, double limit, float* y,
                       float* es, float* ns, float* ds, float* ycs, float* cs) {
  if (es)
    return forward<float, true>(B, L, D, w, k, v, bonus, full, limit, y, es, ns, ds, ycs, cs);
  return forward<float, false>(B, L, D, w, k, v, bonus, full, limit, y, es, ns, ds, ycs, cs);
}

int sg_wkv_forward_f64(int64_t B, int64_t L, int64_t D, const double* w, const double* k,
                       const double* v, const double* bonus, int full, double limit, double* y,
                       double* es, double* ns, double* ds, double* ycs, double* cs) {
  if (es)
    return forward<double, true>(B, L, D, w, k, v, bonus, full, limit, y, es, ns, ds, ycs, cs);
  return forward<double, false>(B, L, D, w, k, v, bonus, full, limit, y, es, ns, ds, ycs, cs);
}

void sg_wkv_backward_f32(int64_t B, int64_t L, int64_t D, const float* g, const float* es,
                         const float* ns, const float* ds, const float* ycs, const float* v,
                         const float* cs, const float* bonus, int full, float* dw, float* dk,
                         float* dv, float* du) {
  backward<float>(B, L, D, g, es, ns, ds, ycs, v, cs, bonus, full, dw, dk, dv, du);
}

void sg_wkv_backward_f64(int64_t B, int64_t L, int64_t D, const double* g, const double* es,
                         const double* ns, const double* ds, const double* ycs, const double* v,
                         const double* cs, const double* bonus, int full, double* dw,
                         double* dk, double* dv, double* du) {
  backward<double>(B, L, D, g, es, ns, ds, ycs, v, cs, bonus, full, dw, dk, dv, du);
}

int sg_wkv_abi() { return 4; }

}
"""

# -O3 for the vectoriser; no -ffast-math (the kernel relies on IEEE rounding and NaN tests).
BASE_CFLAGS = ("-O3", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off")

_lock = threading.Lock()
_kernel: Kernel | None = None
_tried = False
status = "not loaded"          # why the kernel is (not) in use, for the benchmark and the tests


def enabled() -> bool:
    """Return False when ``SKILLGRAPH_WKV_EXT`` is set to 0 / false / off / no."""
    return os.environ.get(ENV_SWITCH, "1").strip().lower() not in ("0", "false", "off", "no")


def cflags() -> list[str]:
    """Compiler flags: AVX2 and FMA where torch found them on this CPU (8 floats a step)."""
    flags = list(BASE_CFLAGS)
    if torch.backends.cpu.get_cpu_capability() in ("AVX2", "AVX512"):
        flags += ["-mavx2", "-mfma"]
    return flags


def extension_name() -> str:
    """Return the build's name: the source, flags and torch version hashed."""
    h = hashlib.sha1("\0".join([SOURCE, *cflags(), torch.__version__]).encode()).hexdigest()
    return f"skillgraph_wkv_{h[:12]}"


def build_directory() -> Path:
    """Where the kernel is built: a folder of torch's extension cache."""
    root = os.environ.get("TORCH_EXTENSIONS_DIR")
    if not root:
        from torch.utils.cpp_extension import get_default_build_root

        root = get_default_build_root()
    return Path(root) / extension_name()


class Kernel:
    """The loaded library's four entry points (raw pointers; contiguous inputs)."""

    def __init__(self, path: str):
        lib = ctypes.CDLL(path)
        if lib.sg_wkv_abi() != 4:
            raise RuntimeError("unexpected WKV kernel ABI")
        i64, ptr, cint, dbl = ctypes.c_int64, ctypes.c_void_p, ctypes.c_int, ctypes.c_double
        for suffix in ("f32", "f64"):
            fwd = getattr(lib, f"sg_wkv_forward_{suffix}")
            fwd.argtypes = [i64, i64, i64, ptr, ptr, ptr, ptr, cint, dbl] + [ptr] * 6
            fwd.restype = cint
            bwd = getattr(lib, f"sg_wkv_backward_{suffix}")
            bwd.argtypes = [i64, i64, i64] + [ptr] * 8 + [cint] + [ptr] * 4
            bwd.restype = None
        self.path = path
        self.forward = {torch.float32: lib.sg_wkv_forward_f32,
                        torch.float64: lib.sg_wkv_forward_f64}
        self.backward = {torch.float32: lib.sg_wkv_backward_f32,
                         torch.float64: lib.sg_wkv_backward_f64}


def _build() -> Kernel:
    folder = build_directory()
    src = folder / "wkv_kernel.cpp"
    lib = folder / f"{extension_name()}.so"
    # built before (the name hashes source, flags and torch) and no build under way: load it
    # directly, without importing cpp_extension and running ninja (about 0.7 s a process)
    if lib.is_file() and not (folder / "lock").exists() and src.is_file() \
            and src.read_text() == SOURCE:
        try:
            return Kernel(str(lib))
        except OSError:
            pass
    from torch.utils import cpp_extension

    if not cpp_extension.is_ninja_available():
        raise RuntimeError("ninja is not available")
    folder.mkdir(parents=True, exist_ok=True)
    # written only when it differs, so that ninja sees an up-to-date build in later processes
    if not src.is_file() or src.read_text() != SOURCE:
        tmp = folder / f"wkv_kernel.cpp.{os.getpid()}.tmp"
        tmp.write_text(SOURCE)
        os.replace(tmp, src)
    path = cpp_extension.load(name=extension_name(), sources=[str(src)], extra_cflags=cflags(),
                              build_directory=str(folder), is_python_module=False,
                              verbose=False)
    return Kernel(str(path))


def kernel() -> Kernel | None:
    """Return the compiled kernel, built or loaded on the first call; None where it cannot."""
    global _kernel, _tried, status
    if _tried:
        return _kernel if enabled() else None
    if not enabled():
        status = f"off ({ENV_SWITCH}=0)"
        return None
    with _lock:
        if not _tried:
            try:
                _kernel = _build()
                status = "compiled kernel"
            except Exception as err:   # noqa: BLE001 - any failure means the torch fallback
                _kernel = None
                status = f"unavailable ({type(err).__name__}: {str(err).strip()[:200]})"
                log.debug("WKV kernel unavailable, using the pure-torch closed form: %s", err)
            _tried = True
    return _kernel


def reset() -> None:
    """Forget the loaded kernel (tests): the next :func:`kernel` call builds or loads again."""
    global _kernel, _tried, status
    with _lock:
        _kernel, _tried, status = None, False, "not loaded"
