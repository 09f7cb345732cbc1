import numpy as np
import pytest

from skillgraph.policy import OutOfDistributionError, PolicyInputError


def test_predict_any_resolution(tiny_policy):
    rgb = np.random.default_rng(0).integers(0, 255, size=(480, 640, 3), dtype=np.uint8)
    p = tiny_policy.predict(rgb)
    assert p.a_in.shape == p.a_star.shape == (6,)
    assert any(np.array_equal(p.a_star, m) for m in tiny_policy.gmm.means)    # snap (default)
    assert 0 <= p.component < tiny_policy.gmm.n_components
    assert p.mahalanobis >= 0 and np.isfinite(p.log_likelihood)
    small = tiny_policy.predict(rgb[::8, ::8].copy())                            # 80 x 60
    assert small.a_in.shape == (6,)
    none = tiny_policy.predict(rgb, mode="none")
    assert np.array_equal(none.a_star, none.a_in) and np.array_equal(none.a_in, p.a_in)


def test_predict_rejects_bad_frames(tiny_policy):
    with pytest.raises(PolicyInputError, match="uint8"):
        tiny_policy.predict(np.zeros((64, 64, 3), dtype=np.float32))
    with pytest.raises(PolicyInputError, match="H, W, 3"):
        tiny_policy.predict(np.zeros((64, 64), dtype=np.uint8))


def test_gate_refuses_a_far_prediction(tiny_policy):
    gmm = tiny_policy.gmm
    far = gmm.means[0] + 10.0
    with pytest.raises(OutOfDistributionError):
        gmm.refine(far, "gate")
