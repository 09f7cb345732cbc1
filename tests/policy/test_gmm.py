import numpy as np
import pytest

from skillgraph.errors import CheckpointError, SkillGraphError
from skillgraph.policy import ActionGMM, GMMConfig, OutOfDistributionError


def _fit(points, config):
    return ActionGMM(config).fit(points)


def test_fit_recovers_the_clusters(clustered):
    pts, centres, cfg = clustered
    gmm = _fit(pts, cfg)
    dist = np.linalg.norm(gmm.means[:, None] - centres[None], axis=-1)
    assert np.allclose(dist.min(axis=0), 0, atol=0.05)
    assert sorted(dist.argmin(axis=0).tolist()) == [0, 1, 2]
    assert np.allclose(gmm.weights, 1 / 3, atol=1e-3)


def test_snap_returns_the_nearest_component_mean(clustered):
    pts, centres, cfg = clustered
    gmm = _fit(pts, cfg)
    r = gmm.refine(centres[1] + 0.03)
    assert r.mode == "snap"
    assert any(np.array_equal(r.a_star, m) for m in gmm.means)
    assert np.allclose(r.a_star, centres[1], atol=0.05)
    assert r.mahalanobis == pytest.approx(gmm.mahalanobis(centres[1] + 0.03)[0].min())


def test_none_keeps_a_in(clustered):
    pts, _, cfg = clustered
    gmm = _fit(pts, cfg)
    a = pts[0] + 0.01
    assert np.array_equal(gmm.refine(a, "none").a_star, a)


def test_gate_keeps_in_distribution_and_refuses_far_away(clustered):
    pts, centres, cfg = clustered
    gmm = _fit(pts, cfg.model_copy(update={"mode": "gate"}))
    assert np.array_equal(gmm.refine(centres[0]).a_star, centres[0])
    with pytest.raises(OutOfDistributionError, match="outside the demonstrations") as err:
        gmm.refine(centres[0] + 1.0)
    assert isinstance(err.value, SkillGraphError)
    assert err.value.log_likelihood < err.value.threshold == gmm.gate_threshold
    assert "\n" not in str(err.value)
    # calibrated on the training data: ~1% of the training points fall below it
    below = (gmm.log_likelihood(pts) < gmm.gate_threshold).mean()
    assert below <= 0.02


def test_blend_moves_toward_the_mean_more_the_farther_it_is(clustered):
    pts, centres, cfg = clustered
    gmm = _fit(pts, cfg.model_copy(update={"mode": "blend"}))
    k = int(gmm.refine(centres[2]).component)
    mu = gmm.means[k]
    near = mu + 0.01
    assert np.array_equal(gmm.refine(near).a_star, near)               # inside: untouched
    assert np.allclose(gmm.refine(mu + 0.5).a_star, mu)                # far: snapped
    sd = np.sqrt(np.diag(gmm.covariances[k]))
    mid = mu + 1.6 * sd                                                # l ~ 3.9
    out = gmm.refine(mid).a_star
    assert np.all(np.abs(out - mu) < np.abs(mid - mu)) and not np.allclose(out, mu)


def test_fewer_samples_than_components_reduces_k():
    pts = np.random.default_rng(0).normal(size=(4, 6))
    with pytest.warns(UserWarning, match="using 4 components"):
        gmm = ActionGMM(GMMConfig(n_components=6)).fit(pts)
    assert gmm.n_components == 4 and gmm.reduced_from == 6


def test_safetensors_round_trip_is_identical(tmp_path, clustered):
    pts, _, cfg = clustered
    gmm = _fit(pts, cfg.model_copy(update={"mode": "gate"}))
    gmm.save(tmp_path / "gmm.safetensors")
    back = ActionGMM.load(tmp_path / "gmm.safetensors")
    probe = np.concatenate([pts, pts + 0.3])
    assert np.array_equal(back.log_likelihood(probe), gmm.log_likelihood(probe))
    assert np.array_equal(back.mahalanobis(probe), gmm.mahalanobis(probe))
    assert back.gate_threshold == gmm.gate_threshold and back.config == gmm.config
    for name in ("weights", "means", "covariances"):
        assert np.array_equal(getattr(back, name), getattr(gmm, name))
    assert (tmp_path / "gmm.safetensors").read_bytes()[8:9] == b"{"   # a safetensors header


def test_load_rejects_bad_files(tmp_path, clustered):
    pts, _, cfg = clustered
    bad = tmp_path / "gmm.safetensors"
    bad.write_bytes(b"not a tensor file")
    with pytest.raises(CheckpointError, match="not a readable safetensors"):
        ActionGMM.load(bad)
    with pytest.raises(CheckpointError, match="missing"):
        ActionGMM.load(tmp_path / "absent.safetensors")
    gmm = _fit(pts, cfg)
    arrays = gmm.to_tensors()
    del arrays["means"]
    with pytest.raises(CheckpointError, match="missing tensor.*means"):
        ActionGMM.from_tensors(arrays, gmm.metadata())


def test_refine_log_likelihood_is_scikit_learns(clustered):
    """refine() computes log P(a_in) from its own distances: score_samples' value."""
    pts, centres, cfg = clustered
    gmm = _fit(pts, cfg)
    for a in (centres[0] + 0.02, centres[2] - 0.1, centres[1] + 3.0, pts[5]):
        r = gmm.refine(a, "none")
        assert r.log_likelihood == pytest.approx(float(gmm.log_likelihood(a)[0]), abs=1e-9,
                                                 rel=1e-12)
        assert r.mahalanobis == pytest.approx(float(gmm.mahalanobis(a)[0].min()), rel=1e-12)
