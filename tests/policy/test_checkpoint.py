import json

import numpy as np
import pytest
from safetensors.torch import load_file, save_file

from skillgraph.errors import CheckpointError
from skillgraph.policy import ActionGMM, load_checkpoint, read_meta, save_checkpoint
from skillgraph.policy.checkpoint import CONFIG_FILE, GMM_FILE, MODEL_FILE


@pytest.fixture
def saved(tmp_path, tiny_policy):
    return save_checkpoint(tmp_path / "side_grasp", tiny_policy), tiny_policy


def _frames(n=3, seed=0, h=480, w=640):
    return np.random.default_rng(seed).integers(0, 255, size=(n, h, w, 3), dtype=np.uint8)


def _one_line_error(fn, match):
    with pytest.raises(CheckpointError, match=match) as err:
        fn()
    assert "\n" not in str(err.value)
    return err.value


def test_round_trip_predicts_exactly_the_same(saved):
    path, policy = saved
    back = load_checkpoint(path, expect_skill="side_grasp", expect_robot="humanoid")
    frames = _frames()
    assert np.array_equal(back.predict_a_in(frames), policy.predict_a_in(frames))
    p, q = back.predict(frames[0]), policy.predict(frames[0])
    assert np.array_equal(p.a_in, q.a_in) and np.array_equal(p.a_star, q.a_star)
    assert p.log_likelihood == q.log_likelihood


def test_folder_is_self_describing(saved):
    path, _ = saved
    assert sorted(f.name for f in path.iterdir()) == [CONFIG_FILE, GMM_FILE, MODEL_FILE]
    meta = json.loads((path / CONFIG_FILE).read_text())
    assert meta["type"] == "rasnet" and meta["units"] == "rad"
    assert meta["input"]["width"] == 64 and meta["input"]["channel_order"] == "RGB"
    assert len(meta["joint_names"]) == 6 and meta["model"]["output_dim"] == 6
    assert set(meta["files"]) == {MODEL_FILE, GMM_FILE}
    assert read_meta(path).skill == "side_grasp"
    assert path.stat().st_mode & 0o777 == 0o755                          # not mkdtemp's 0700
    assert all(f.stat().st_mode & 0o777 == 0o644 for f in path.iterdir())


def test_missing_folder_and_config(tmp_path, saved):
    path, _ = saved
    _one_line_error(lambda: load_checkpoint(tmp_path / "nope"), "folder not found")
    (path / CONFIG_FILE).unlink()
    _one_line_error(lambda: load_checkpoint(path), "config.json is missing")


def test_bad_json_and_bad_fields(saved):
    path, _ = saved
    cfg = path / CONFIG_FILE
    good = cfg.read_text()
    cfg.write_text(good[:-20])
    _one_line_error(lambda: load_checkpoint(path), "not valid JSON")
    doc = json.loads(good)
    doc["type"] = "diffusion"
    cfg.write_text(json.dumps(doc))
    _one_line_error(lambda: load_checkpoint(path), "unknown checkpoint type 'diffusion'; "
                                                   "available: rasnet")
    doc = json.loads(good)
    doc["joint_names"] = doc["joint_names"][:5]
    cfg.write_text(json.dumps(doc))
    _one_line_error(lambda: load_checkpoint(path), "5 joint_names")


def test_wrong_skill_or_robot(saved):
    path, _ = saved
    _one_line_error(lambda: load_checkpoint(path, expect_skill="pour"),
                    "skill 'side_grasp', expected 'pour'")
    _one_line_error(lambda: load_checkpoint(path, expect_robot="aloha"),
                    "robot 'humanoid', expected 'aloha'")


def test_corrupt_model_file(saved):
    path, _ = saved
    f = path / MODEL_FILE
    data = bytearray(f.read_bytes())
    data[len(data) // 2] ^= 0xFF
    f.write_bytes(bytes(data))
    _one_line_error(lambda: load_checkpoint(path), "corrupt")
    _drop_hashes(path)
    f.write_bytes(b"\x00" * 100)
    _one_line_error(lambda: load_checkpoint(path), "not a readable safetensors")


def _drop_hashes(path):
    doc = json.loads((path / CONFIG_FILE).read_text())
    doc["files"] = {}
    (path / CONFIG_FILE).write_text(json.dumps(doc))


def test_missing_tensor_and_shape_mismatch(saved):
    path, _ = saved
    _drop_hashes(path)
    f = path / MODEL_FILE
    state = load_file(str(f))
    first = sorted(state)[0]
    save_file({k: v for k, v in state.items() if k != first}, str(f))
    _one_line_error(lambda: load_checkpoint(path), f"missing tensor '{first}'")
    doc = json.loads((path / CONFIG_FILE).read_text())
    doc["model"]["head_channels"] = 4
    save_file(state, str(f))
    (path / CONFIG_FILE).write_text(json.dumps(doc))
    _one_line_error(lambda: load_checkpoint(path), "has shape")


def test_missing_or_corrupt_gmm(saved):
    path, _ = saved
    (path / GMM_FILE).write_bytes(b"garbage")
    _one_line_error(lambda: load_checkpoint(path), "gmm.safetensors: corrupt")
    (path / GMM_FILE).unlink()
    _one_line_error(lambda: load_checkpoint(path), "gmm.safetensors is missing")


def test_failed_save_leaves_the_existing_checkpoint_intact(saved, monkeypatch):
    path, policy = saved
    before = {f.name: f.read_bytes() for f in path.iterdir()}

    def disk_full(self, p):
        (p.parent / "partial").write_bytes(b"x")
        raise OSError("No space left on device")

    monkeypatch.setattr(ActionGMM, "save", disk_full)
    with pytest.raises(OSError, match="No space"):
        save_checkpoint(path, policy)
    assert {f.name: f.read_bytes() for f in path.iterdir()} == before
    assert [p.name for p in path.parent.iterdir()] == [path.name]      # no temp folder left
    load_checkpoint(path)


def test_save_replaces_an_existing_checkpoint(saved, tiny_config, tiny_dataset, policy_factory):
    path, _ = saved
    other = policy_factory(tiny_config, tiny_dataset.targets + 1.0, skill="lift_up")
    save_checkpoint(path, other)
    assert load_checkpoint(path).skill == "lift_up"
    assert [p.name for p in path.parent.iterdir()] == [path.name]
