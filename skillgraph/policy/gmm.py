"""The Gaussian mixture over demonstrated joint configurations and the refinement of a_in.

eq:GMM: P(x | Theta) = sum_k alpha_k N(x | mu_k, Sigma_k), K = 6, full covariances, fitted by EM
(scikit-learn). eq:regression: the refined action is the mean of the component nearest to a_in
in Mahalanobis distance ``l_k = sqrt((a_in - mu_k)^T Sigma_k^-1 (a_in - mu_k))``.

Refinement modes (``GMMConfig.mode``):

* ``snap`` -- the paper: a* = mu_argmin(l_k). Only ever returns one of K demonstrated means.
* ``none`` -- a* = a_in (the GMM still reports component, distance and likelihood).
* ``gate`` -- a* = a_in when it is in distribution; when its mixture log-likelihood is below a
  threshold calibrated on the training data (the ``gate_percentile`` percentile of the training
  samples' log-likelihoods, minus ``gate_margin`` nats), :class:`OutOfDistributionError` is
  raised instead of moving the arm to an unlikely pose.
* ``blend`` -- a* = a_in + beta (mu_k - a_in) for the nearest component, with beta rising
  linearly from 0 to 1 as l_k^2 goes from the chi^2_D quantile ``blend_inner`` to ``blend_outer``:
  a_in is kept where the component makes it plausible and snapped where it does not.

The parameters (weights, means, covariances, precisions_cholesky, all float64) and the
calibration serialise to safetensors and reload into an equivalent scikit-learn mixture,
without pickle.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.stats import chi2
from sklearn.mixture import GaussianMixture

from skillgraph.errors import CheckpointError
from skillgraph.policy.configuration_rasnet import GMMConfig
from skillgraph.policy.errors import OutOfDistributionError, PolicyInputError

_TENSORS = ("weights", "means", "covariances", "precisions_cholesky", "gate_threshold",
            "train_log_likelihood")


class Refinement(NamedTuple):
    """Result of :meth:`ActionGMM.refine`.

    Attributes:
        a_star: The refined action, (D,), radians.
        component: Index of the component nearest to a_in (Mahalanobis).
        mahalanobis: l_k of that component (dimensionless).
        log_likelihood: log P(a_in | Theta) (nats).
        mode: The refinement mode used.

    """

    a_star: np.ndarray
    component: int
    mahalanobis: float
    log_likelihood: float
    mode: str


class ActionGMM:
    """A fitted (or reloaded) mixture plus its gate calibration.

    Args:
        config: Mixture size, regularisation, seed and refinement mode.

    """

    def __init__(self, config: GMMConfig | None = None):
        self.config = config or GMMConfig()
        self.mixture: GaussianMixture | None = None
        self.gate_threshold: float | None = None
        self.train_log_likelihood: np.ndarray | None = None
        self.reduced_from: int | None = None  # requested K when fewer samples forced a smaller one

    # ------------------------------------------------------------------ fitting
    def fit(self, actions: np.ndarray) -> ActionGMM:
        """Fit on demonstrated joint configurations, (N, D) radians; returns self.

        With N < K the mixture gets K = N components (a warning says so).
        """
        x = np.asarray(actions, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] < 1 or not np.isfinite(x).all():
            raise PolicyInputError("GMM training actions", "a finite (N, D) array with N >= 1",
                                   f"shape {x.shape}")
        cfg = self.config
        k = cfg.n_components
        if x.shape[0] < k:
            warnings.warn(f"only {x.shape[0]} demonstrations for a {k}-component GMM; "
                          f"using {x.shape[0]} components", stacklevel=2)
            self.reduced_from, k = k, x.shape[0]
        scale = float(x.var(axis=0).mean()) if x.shape[0] > 1 else 1.0
        reg = max(cfg.reg_covar_scale * scale, cfg.reg_covar_min)
        self.mixture = GaussianMixture(
            n_components=k, covariance_type="full", reg_covar=reg, n_init=cfg.n_init,
            max_iter=cfg.max_iter, random_state=cfg.seed).fit(x)
        self.train_log_likelihood = self.mixture.score_samples(x)
        self.gate_threshold = float(
            np.percentile(self.train_log_likelihood, cfg.gate_percentile) - cfg.gate_margin)
        return self

    # ------------------------------------------------------------------ queries
    @property
    def fitted(self) -> bool:
        return self.mixture is not None

    @property
    def n_components(self) -> int:
        return self._fitted().n_components

    @property
    def dim(self) -> int:
        return self._fitted().means_.shape[1]

    @property
    def means(self) -> np.ndarray:
        """mu_k, (K, D) radians."""
        return self._fitted().means_

    @property
    def covariances(self) -> np.ndarray:
        """Sigma_k, (K, D, D) rad^2."""
        return self._fitted().covariances_

    @property
    def weights(self) -> np.ndarray:
        """alpha_k, (K,)."""
        return self._fitted().weights_

    def _fitted(self) -> GaussianMixture:
        if self.mixture is None:
            raise CheckpointError("the action GMM is not fitted; call fit() or load it")
        return self.mixture

    def _points(self, a: np.ndarray) -> np.ndarray:
        x = np.asarray(a, dtype=np.float64)
        x2 = x.reshape(1, -1) if x.ndim == 1 else x
        if x2.ndim != 2 or x2.shape[1] != self.dim or not np.isfinite(x2).all():
            raise PolicyInputError("joint configuration", f"finite values of shape ({self.dim},) "
                                   f"or (N, {self.dim})", f"shape {x.shape}")
        return x2

    def log_likelihood(self, a: np.ndarray) -> np.ndarray:
        """Log P(a | Theta) (nats) for (D,) -> (1,) or (N, D) -> (N,)."""
        return self._fitted().score_samples(self._points(a))

    def mahalanobis(self, a: np.ndarray) -> np.ndarray:
        """l_k of (D,) -> (1, K) or (N, D) -> (N, K), via the precision Cholesky factors."""
        return np.sqrt(self._squared_mahalanobis(self._points(a)))

    def _squared_mahalanobis(self, x: np.ndarray) -> np.ndarray:
        """l_k^2 of checked points (N, D) -> (N, K)."""
        m = self._fitted()
        diff = x[:, None, :] - m.means_[None]                       # (N, K, D)
        y = np.einsum("nkd,kde->nke", diff, m.precisions_cholesky_)  # Sigma^-1 = P P^T
        return np.square(y).sum(axis=-1)

    def _log_likelihood_from(self, squared: np.ndarray) -> float:
        """Return log P(a) of one point from its l_k^2 (K,): :meth:`log_likelihood`, unchecked.

        scikit-learn's formula for full covariances, log sum_k alpha_k N(a | mu_k, Sigma_k) =
        logsumexp_k(log alpha_k - (D log 2 pi + l_k^2) / 2 + log det P_k), from the distances
        :meth:`refine` has already computed (score_samples' input validation alone takes
        ~0.15 ms, most of a refinement).
        """
        m = self._fitted()
        log_det = np.log(np.diagonal(m.precisions_cholesky_, axis1=1, axis2=2)).sum(axis=1)
        z = np.log(m.weights_) - 0.5 * (self.dim * np.log(2 * np.pi) + squared) + log_det
        top = z.max()
        return float(top + np.log(np.exp(z - top).sum()))

    # ------------------------------------------------------------------ refinement
    def refine(self, a_in: np.ndarray, mode: str | None = None) -> Refinement:
        """Refine one prediction a_in, (D,) radians, with ``mode`` (default: the config's).

        Raises:
            OutOfDistributionError: ``gate`` mode and log P(a_in) below the threshold.

        """
        mode = mode or self.config.mode
        x = self._points(a_in)
        a = x[0]
        squared = self._squared_mahalanobis(x)[0]
        dist = np.sqrt(squared)
        k = int(np.argmin(dist))
        ll = self._log_likelihood_from(squared)
        mu = self.means[k].copy()
        if mode == "snap":
            a_star = mu
        elif mode == "none":
            a_star = a.copy()
        elif mode == "gate":
            if ll < self.gate_threshold:
                n = len(self.train_log_likelihood)
                raise OutOfDistributionError(
                    a, ll, self.gate_threshold, k, float(dist[k]),
                    f"{self.config.gate_percentile:g}th percentile of {n} training samples"
                    + (f" minus {self.config.gate_margin:g}" if self.config.gate_margin else ""))
            a_star = a.copy()
        elif mode == "blend":
            inner = chi2.ppf(self.config.blend_inner, self.dim)
            outer = chi2.ppf(self.config.blend_outer, self.dim)
            beta = float(np.clip((dist[k] ** 2 - inner) / (outer - inner), 0.0, 1.0))
            a_star = a + beta * (mu - a)
        else:
            raise PolicyInputError("GMM mode", "one of snap, none, gate, blend", repr(mode))
        return Refinement(a_star, k, float(dist[k]), ll, mode)

    # ------------------------------------------------------------------ serialisation
    def to_tensors(self) -> dict[str, np.ndarray]:
        """Return the parameters and calibration as float64 arrays (safetensors-ready)."""
        m = self._fitted()
        return {
            "weights": m.weights_, "means": m.means_, "covariances": m.covariances_,
            "precisions_cholesky": m.precisions_cholesky_,
            "gate_threshold": np.array([self.gate_threshold], dtype=np.float64),
            "train_log_likelihood": self.train_log_likelihood,
        }

    def metadata(self) -> dict[str, str]:
        """Return the string metadata stored in the safetensors header."""
        meta = {"config": self.config.model_dump_json(), "format": "skillgraph.action_gmm/1"}
        if self.reduced_from is not None:
            meta["reduced_from"] = str(self.reduced_from)
        return meta

    def save(self, path: str | Path) -> None:
        """Write ``path`` (a .safetensors file)."""
        from safetensors.numpy import save_file

        arrays = {k: np.ascontiguousarray(v, dtype=np.float64)
                  for k, v in self.to_tensors().items()}
        save_file(arrays, str(path), metadata=self.metadata())

    @classmethod
    def load(cls, path: str | Path) -> ActionGMM:
        """Read a file written by :meth:`save`; raises CheckpointError on any defect."""
        from safetensors import safe_open

        path = Path(path)
        if not path.is_file():
            raise CheckpointError(f"{path}: file is missing")
        try:
            with safe_open(str(path), framework="numpy") as f:
                meta = f.metadata() or {}
                arrays = {k: f.get_tensor(k) for k in f.keys()}
        except Exception as exc:  # safetensors raises several types for a bad header/body
            raise CheckpointError(f"{path}: not a readable safetensors file ({exc})") from exc
        return cls.from_tensors(arrays, meta, source=str(path))

    @classmethod
    def from_tensors(cls, arrays: dict[str, np.ndarray], meta: dict[str, str],
                     source: str = "gmm") -> ActionGMM:
        """Rebuild from :meth:`to_tensors` / :meth:`metadata`; validates every shape."""
        missing = [k for k in _TENSORS if k not in arrays]
        if missing:
            raise CheckpointError(f"{source}: missing tensor(s) {', '.join(missing)}")
        try:
            config = GMMConfig.model_validate_json(meta.get("config", "{}"))
        except ValueError as exc:
            raise CheckpointError(f"{source}: bad GMM config in the header ({exc})") from exc
        w, mu = arrays["weights"], arrays["means"]
        cov, pc = arrays["covariances"], arrays["precisions_cholesky"]
        if mu.ndim != 2 or w.shape != (mu.shape[0],) or cov.shape != (*mu.shape, mu.shape[1]) \
                or pc.shape != cov.shape:
            raise CheckpointError(
                f"{source}: inconsistent shapes: weights {w.shape}, means {mu.shape}, "
                f"covariances {cov.shape}, precisions_cholesky {pc.shape}")
        k, d = mu.shape
        mix = GaussianMixture(n_components=k, covariance_type="full")
        mix.weights_, mix.means_, mix.covariances_ = w, mu, cov
        mix.precisions_cholesky_ = pc
        mix.precisions_ = np.einsum("kij,klj->kil", pc, pc)
        mix.converged_, mix.n_iter_, mix.lower_bound_, mix.n_features_in_ = True, 0, -np.inf, d
        gmm = cls(config)
        gmm.mixture = mix
        gmm.gate_threshold = float(arrays["gate_threshold"].reshape(-1)[0])
        gmm.train_log_likelihood = arrays["train_log_likelihood"]
        if "reduced_from" in meta:
            gmm.reduced_from = int(meta["reduced_from"])
        return gmm
