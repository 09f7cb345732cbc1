"""The state input: the predicted joints as they are when the skill starts, beside the frame.

The synthetic task: the key pose is a linear function of the square's centre plus one of the
joints now (a deliver's family is set by how the arm already holds the object, which the frame
does not show). Only a network given the state can fit it.
"""

import numpy as np
import pytest
import torch
from demos_fakes import FakeRunner, one_thread  # noqa: F401

from skillgraph.demos import collect, train_skill
from skillgraph.demos.loading import load_demos
from skillgraph.demos.mirroring import mirror_demos
from skillgraph.policy import (
    PolicyInputError,
    RASNet,
    RASNetConfig,
    TrainConfig,
    load_checkpoint,
    train,
)
from skillgraph.policy.data import DemoDataset, resize_regions
from skillgraph.policy.synthetic import square_dataset
from skillgraph.policy.training import fit_centroid_prior
from skillgraph.registry import load_robot

TINY = dict(image_width=64, image_height=64, channels=(8, 16, 16, 32), head_channels=8,
            target_channel="box", head_pool="softargmax", head_target="centroid",
            head_norm=True, centroid_degree=2, centroid_prior=True)


def _with_state(n: int, dim: int, seed: int) -> DemoDataset:
    """Squares whose key pose also depends on the state: target = f(centre) + 2 * state."""
    d = square_dataset(n=n, width=64, height=64, dim=dim, seed=seed, regions=True)
    states = np.random.default_rng(seed).choice([-1.0, 1.0], size=(n, dim)) * 0.8
    return DemoDataset(d.frames, d.targets + 2.0 * states, ids=d.ids, regions=d.regions,
                       states=states)


def _regions(d) -> torch.Tensor:
    return torch.from_numpy(resize_regions(d.regions, 64, 64))[:, None]


def test_the_prior_fits_a_pose_set_by_the_state_only_when_given_it():
    d = _with_state(60, 4, seed=3)
    y = torch.from_numpy(d.targets).float()
    s = torch.from_numpy(d.states).float()
    x = torch.cat([torch.randn(20, 3, 64, 64), _regions(d)[40:]], dim=1)
    with_state = RASNet(RASNetConfig(**TINY, output_dim=4, state_input=True)).eval()
    fit_centroid_prior(with_state, _regions(d)[:40], y[:40], ridge=1e-6, states=s[:40])
    blind = RASNet(RASNetConfig(**TINY, output_dim=4)).eval()
    fit_centroid_prior(blind, _regions(d)[:40], y[:40], ridge=1e-6)
    with torch.no_grad():
        err = (with_state(x, s[40:]) - y[40:]).abs().max().item()
        err_blind = (blind(x) - y[40:]).abs().max().item()
    assert err < 1e-3                 # unseen squares and states
    assert err_blind > 1.0            # the state's +-1.6 is not in the frame


def test_a_state_network_needs_its_state_and_a_plain_one_refuses_it():
    net = RASNet(RASNetConfig(**TINY, output_dim=4, state_input=True)).eval()
    x = torch.cat([torch.randn(2, 3, 64, 64), torch.zeros(2, 1, 64, 64)], dim=1)
    x[:, 3, 10:20, 10:20] = 1.0
    for train_mode in (False, True):   # the inference form and the reference path alike
        net.train(train_mode)
        with pytest.raises(ValueError, match="takes the state"):
            net(x)
        with pytest.raises(ValueError, match=r"state must be \(2, 4\)"):
            net(x, torch.zeros(2, 3))
    plain = RASNet(RASNetConfig(**TINY, output_dim=4)).eval()
    with pytest.raises(ValueError, match="takes no state"):
        plain(x, torch.zeros(2, 4))


def test_the_inference_form_agrees_with_the_reference_and_reads_the_state():
    torch.manual_seed(0)
    net = RASNet(RASNetConfig(**TINY, output_dim=4, state_input=True))
    with torch.no_grad():
        net.head.linear.weight.normal_()
        net.prior.weight.normal_()
    x = torch.cat([torch.randn(3, 3, 64, 64), torch.zeros(3, 1, 64, 64)], dim=1)
    x[:, 3, 20:40, 5:30] = 1.0
    s = torch.randn(3, 4)
    net.eval()
    with torch.inference_mode():
        fast = net(x, s)
        moved = net(x, s + 0.5)
    with torch.enable_grad():    # the reference path: eval mode, gradients on
        ref = net(x, s).detach()
    assert torch.allclose(fast, ref, atol=1e-5, rtol=0)
    assert (moved - fast).abs().max() > 1e-3


def test_training_with_the_state_lowers_the_loss_and_round_trips(tmp_path):
    d = _with_state(24, 6, seed=1)
    cfg = RASNetConfig(**TINY, state_input=True)
    tcfg = TrainConfig(epochs=3, batch_size=4, lr=2e-3, warmup_epochs=0, patience=0,
                       val_fraction=0.25)
    res = train(d, cfg, tmp_path / "ck", robot="r", skill="s", train_config=tcfg,
                progress=False)
    losses = [h.train_loss for h in res.history]
    assert losses[-1] < losses[0]
    policy = load_checkpoint(tmp_path / "ck")
    assert policy.needs_state
    names = policy.joint_names
    state = dict(zip(names, d.states[0].tolist(), strict=True))
    a = res.policy.predict(d.frames[0], target=d.regions[0], state=state).a_in
    b = policy.predict(d.frames[0], target=d.regions[0], state=state).a_in
    assert np.array_equal(a, b)
    other = dict(zip(names, (-d.states[0]).tolist(), strict=True))
    assert not np.allclose(policy.predict(d.frames[0], target=d.regions[0], state=other).a_in,
                           b)
    with pytest.raises(PolicyInputError, match="state"):
        policy.predict(d.frames[0], target=d.regions[0])
    with pytest.raises(PolicyInputError, match=f"none for {names[2]!r}"):
        policy.predict(d.frames[0], target=d.regions[0],
                       state={k: v for k, v in state.items() if k != names[2]})
    without = DemoDataset(d.frames, d.targets, ids=d.ids, regions=d.regions)
    with pytest.raises(PolicyInputError, match="dataset states"):
        train(without, cfg, tmp_path / "ck2", robot="r", skill="s", train_config=tcfg,
              progress=False)


def test_a_dataset_state_must_match_the_targets():
    d = square_dataset(n=4, width=32, height=32, dim=3)
    with pytest.raises(PolicyInputError, match="dataset states"):
        DemoDataset(d.frames, d.targets, states=np.zeros((4, 2)))
    with pytest.raises(PolicyInputError, match="finite"):
        DemoDataset(d.frames, d.targets, states=np.full((4, 3), np.nan))


class _MovingStart(FakeRunner):
    """Episodes whose arm starts somewhere different each seed (the fake's start is 0.1)."""

    def __call__(self, case, seed, profile, skill):
        rec = super().__call__(case, seed, profile, skill)
        start = {j: 0.1 + 0.01 * seed + 0.001 * k for k, j in enumerate(rec.episode.start_config)}
        return rec._replace(episode=rec.episode.model_copy(update={"start_config": start}))


@pytest.fixture(scope="module")
def delivers(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos") / "deliver"
    collect("deliver", "humanoid", 8, out_dir=root, run_episode=_MovingStart())
    return root


def test_the_states_are_the_start_of_each_episode_mirrored_with_it(delivers):
    d = load_demos(delivers)
    for i, e in enumerate(d.episodes):
        assert d.dataset.states[i].tolist() == [e.start_config[j] for j in d.joint_names]
    m, _ = mirror_demos(d, load_robot("humanoid"))
    for i, e in enumerate(d.episodes):
        own = list(load_robot("humanoid").arms[e.arm].joints)
        assert m.dataset.states[i].tolist() == [e.start_config[j] for j in own]


def test_a_delivery_trains_with_the_state_by_default(delivers, tmp_path):
    small = RASNetConfig(image_width=32, image_height=32, channels=(8, 16, 16, 32),
                         head_channels=8)
    fast = TrainConfig(batch_size=4, lr=2e-3, warmup_epochs=0, patience=0)
    kw = {"epochs": 1, "config": small, "train_config": fast, "progress": False}
    res, _ = train_skill("deliver", "humanoid", delivers, tmp_path / "a", **kw)
    assert res.policy.needs_state
    res, _ = train_skill("deliver", "humanoid", delivers, tmp_path / "b", state=False, **kw)
    assert not res.policy.needs_state


def _state_policy(joints):
    """make_policy's untrained 32x32 policy, with the state input, mirrored onto the left arm."""
    from demos_fakes import LEFT, make_policy

    from skillgraph.policy import ActionGMM, RASNetPolicy

    base = make_policy(joints=joints)
    torch.manual_seed(0)
    cfg = base.meta.model.model_copy(update={"state_input": True})
    net = RASNet(cfg)
    with torch.no_grad():
        net.head.linear.weight.normal_()
    meta = base.meta.model_copy(update={"model": cfg, "mirrored_arms": {"left": LEFT}})
    return RASNetPolicy(net, ActionGMM(cfg.gmm).fit(np.random.default_rng(0).normal(
        size=(12, len(joints)))), meta)


@pytest.mark.parametrize("arm", ["right", "left"])
def test_the_sim_policy_gives_the_arms_joints_now_as_the_state(arm):
    from demos_fakes import LEFT, RIGHT
    from test_sim_policy import Check, FakeWorld, params

    from skillgraph.policy.sim_policy import RASNetSimPolicy
    from skillgraph.registry import skills

    class Posed(FakeWorld):
        def q_full(self):
            return 0.05 * np.arange(len(self.model.names), dtype=float)

    p, world = _state_policy(RIGHT), Posed()
    kp = RASNetSimPolicy({"side_grasp": p}, gmm_mode="none").key_pose(
        skills.get("side_grasp"), params(arm), world, Check())
    joints = RIGHT if arm == "right" else LEFT
    now = np.array([[world.q_full()[world.model.names.index(j)] for j in joints]])
    rgb = world.obs.rgb if arm == "right" else np.ascontiguousarray(world.obs.rgb[:, ::-1])
    assert np.allclose(kp.q_arm, p.predict_a_in(rgb[None], states=now)[0])
    assert not np.allclose(kp.q_arm, p.predict_a_in(rgb[None], states=now + 0.3)[0])
