import numpy as np
import pytest
import torch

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


def test_region_of_a_mask_for_a_box_contract():
    """A mask given to a box contract becomes its bounding box (rows and columns occupied)."""
    from types import SimpleNamespace

    from skillgraph.policy import RASNetPolicy

    policy = RASNetPolicy.__new__(RASNetPolicy)             # only the contract is needed here
    policy.meta = SimpleNamespace(input=SimpleNamespace(target="box"))
    rgb = np.zeros((48, 64, 3), np.uint8)
    mask = np.zeros((48, 64), np.float32)
    mask[10, 20] = mask[30, 41] = mask[17, 33] = 1.0
    assert policy.target_box(rgb, mask) == (20, 10, 42, 31)
    expected = np.zeros((48, 64), np.float32)
    expected[10:31, 20:42] = 1.0
    assert np.array_equal(policy.region(rgb, mask), expected)
    with pytest.raises(PolicyInputError, match="empty"):
        policy.region(rgb, np.zeros((48, 64)))


@pytest.mark.parametrize("frame", [(480, 640), (240, 320), (96, 128), (384, 640)])
def test_box_targets_skip_the_full_size_map_with_the_same_input(frame):
    """predict()'s box path gives the very input of the region-map path (mirrored too)."""
    from types import SimpleNamespace

    from skillgraph.policy import RASNetPolicy

    policy = RASNetPolicy.__new__(RASNetPolicy)
    policy.meta = SimpleNamespace(input=SimpleNamespace(
        target="box", width=128, height=96, mean=(0.485, 0.456, 0.406),
        std=(0.229, 0.224, 0.225)))
    rng = np.random.default_rng(frame[0])
    h, w = frame
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    mask = np.zeros(frame, np.float32)
    mask[h // 3:h // 2, w // 5:w // 2 + 3] = 1.0
    targets = [np.array([-7.4, 3.5, w / 3 + 0.5, h + 9.0]), mask,
               SimpleNamespace(box=(w * 0.6, h * 0.2, w * 1.1, h * 0.7), mask=None),
               np.array([w * 0.7, 5.0, w * 0.2, 9.0])]                  # an empty box
    integer_factor = h % 96 == 0 and w % 128 == 0
    for target in targets:
        for mirror in (False, True):
            x = policy._box_input(rgb, target, mirror)
            assert (x is not None) == integer_factor
            if x is None:
                continue
            frames, regions = rgb, policy.region(rgb, target)
            if mirror:
                frames, regions = rgb[:, ::-1], regions[:, ::-1]
            ref = policy.preprocess(np.ascontiguousarray(frames)[None],
                                    np.ascontiguousarray(regions)[None])
            assert torch.equal(x, ref)
