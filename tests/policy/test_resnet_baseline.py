import pytest
import torch

from skillgraph.policy.resnet_baseline import ResNet18Regressor

TRUNK_3CH = 11_176_512   # torchvision resnet18 without fc: conv + BatchNorm weights and biases


def _count(module):
    return sum(p.numel() for p in module.parameters())


@pytest.mark.parametrize("out_dim", [6, 12])
def test_standard_parameter_count(out_dim):
    model = ResNet18Regressor(out_dim)
    assert _count(model) == TRUNK_3CH + 512 * out_dim + out_dim
    assert _count(model.fc) == 512 * out_dim + out_dim
    # a 4th input channel adds one 7x7 filter slice per stem output channel
    assert _count(ResNet18Regressor(out_dim, in_channels=4)) == _count(model) + 64 * 7 * 7


@pytest.mark.parametrize("size", [(96, 128), (64, 80)])
def test_maps_images_to_outputs(size):
    model = ResNet18Regressor(6).eval()
    with torch.inference_mode():
        y = model(torch.randn(2, 3, *size))
    assert y.shape == (2, 6) and torch.isfinite(y).all()


@pytest.mark.parametrize("skill", ["side_grasp", "deliver"])   # deliver: with the state input
def test_inference_benchmark_runs_on_a_shipped_checkpoint(skill):
    from skillgraph.policy.benchmark import default_checkpoint, inference_rows, inference_table

    folder = default_checkpoint().parent / skill
    if not (folder / "config.json").is_file():
        pytest.skip("no shipped checkpoint")
    result = inference_rows(folder, calls=2, warmup=1, frame="random")
    names = [r["name"] for r in result["rows"]]
    assert names[:4] == ["predict", "resnet_path", "rasnet", "resnet"]
    assert all(r["min_s"] > 0 and r["median_s"] >= r["min_s"] for r in result["rows"])
    assert result["params"]["resnet18"] == TRUNK_3CH + 64 * 7 * 7 + 513 * 6  # 4 channels, 6 joints
    assert inference_table(result).row_count == len(names)
