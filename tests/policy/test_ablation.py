"""The ablation command's bookkeeping (the training and evaluation it drives: elsewhere)."""

import json

import pytest

from skillgraph.demos.ablation import VARIANTS, _trained, ablate
from skillgraph.demos.training import preset
from skillgraph.errors import CheckpointError, UnknownNameError


def test_every_variant_is_a_valid_change_of_the_preset():
    for changes, what in VARIANTS.values():
        cfg = preset("grounded", **changes)[0]
        assert what and all(getattr(cfg, k) == v for k, v in changes.items())
    # the paper's components each have a row
    assert {"rope", "smb", "cmb", "gsm", "sdfe", "gmm_snap"} <= set(VARIANTS)


def test_unknown_variant_and_a_folder_trained_otherwise_are_refused(tmp_path):
    with pytest.raises(UnknownNameError, match="ablation variant"):
        ablate("side_grasp", "humanoid", tmp_path, ["dropout"])
    assert not _trained(tmp_path / "rope", VARIANTS["rope"][0])        # nothing there yet
    (tmp_path / "rope").mkdir()
    model = preset("grounded")[0].model_dump(mode="json")             # use_rope still True
    (tmp_path / "rope" / "config.json").write_text(json.dumps({"model": model}))
    with pytest.raises(CheckpointError, match="trained with other settings \\(use_rope\\)"):
        _trained(tmp_path / "rope", VARIANTS["rope"][0])
    (tmp_path / "rope" / "config.json").write_text("{")
    with pytest.raises(CheckpointError, match="not a checkpoint config"):
        _trained(tmp_path / "rope", VARIANTS["rope"][0])
