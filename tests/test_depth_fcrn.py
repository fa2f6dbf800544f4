"""FCRN-Depth: output sizes, torchvision weight layout, fast up-projection, berHu, save/load, overfitting."""

import json
import math

import pytest
import torch
import torch.nn.functional as F

from facade3d.depth.fcrn import (
    ARCHITECTURES,
    FCRN,
    INPUT_SIZE,
    OUTPUT_SIZE,
    FastUpProjection,
    ResNetEncoder,
    UpProjection,
    berhu_loss,
    normalize_image,
)

# torchvision.models.resnet, written out: depth -> (bottleneck?, blocks per layer)
TORCHVISION = {18: (False, (2, 2, 2, 2)), 34: (False, (3, 4, 6, 3)), 50: (True, (3, 4, 6, 3))}


@pytest.fixture(autouse=True)
def two_threads():
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(threads)


def bn_entries(prefix, channels):
    return {
        f"{prefix}.weight": (channels,),
        f"{prefix}.bias": (channels,),
        f"{prefix}.running_mean": (channels,),
        f"{prefix}.running_var": (channels,),
        f"{prefix}.num_batches_tracked": (),
    }


def torchvision_layout(depth):
    """Key -> shape of torchvision's resnet{depth}().state_dict(), from its architecture."""
    bottleneck, counts = TORCHVISION[depth]
    expansion = 4 if bottleneck else 1
    layout = {"conv1.weight": (64, 3, 7, 7), **bn_entries("bn1", 64)}
    inplanes = 64
    for layer, (planes, count) in enumerate(zip((64, 128, 256, 512), counts), start=1):
        for index in range(count):
            p = f"layer{layer}.{index}"
            if bottleneck:
                convs = [(planes, inplanes, 1), (planes, planes, 3), (planes * 4, planes, 1)]
            else:
                convs = [(planes, inplanes, 3), (planes, planes, 3)]
            for k, (out, inp, size) in enumerate(convs, start=1):
                layout[f"{p}.conv{k}.weight"] = (out, inp, size, size)
                layout.update(bn_entries(f"{p}.bn{k}", out))
            stride = 2 if layer > 1 and index == 0 else 1
            if stride != 1 or inplanes != planes * expansion:
                layout[f"{p}.downsample.0.weight"] = (planes * expansion, inplanes, 1, 1)
                layout.update(bn_entries(f"{p}.downsample.1", planes * expansion))
            inplanes = planes * expansion
    layout["fc.weight"] = (1000, 512 * expansion)
    layout["fc.bias"] = (1000,)
    return layout


def fake_torchvision_state_dict(depth, seed):
    """Random tensors in torchvision's layout, scaled so activations stay O(1) through the net."""
    generator = torch.Generator().manual_seed(seed)
    state = {}
    for key, shape in torchvision_layout(depth).items():
        if key.endswith("num_batches_tracked"):
            state[key] = torch.tensor(7)
        elif key.endswith("running_var") or (key.endswith(".weight") and len(shape) == 1):
            state[key] = 0.5 + torch.rand(shape, generator=generator)
        elif len(shape) == 4:
            fan_in = shape[1] * shape[2] * shape[3]
            state[key] = torch.randn(shape, generator=generator) * math.sqrt(1.0 / fan_in)
        else:
            state[key] = 0.1 * torch.randn(shape, generator=generator)
    return state


def reference_resnet_features(state, depth, x):
    """torchvision's ResNet forward (no avgpool/fc), written with F.* straight from a state dict."""
    bottleneck, counts = TORCHVISION[depth]

    def bn(t, p):
        return F.batch_norm(t, state[f"{p}.running_mean"], state[f"{p}.running_var"], state[f"{p}.weight"], state[f"{p}.bias"])

    x = F.relu(bn(F.conv2d(x, state["conv1.weight"], stride=2, padding=3), "bn1"))
    x = F.max_pool2d(x, 3, stride=2, padding=1)
    for layer, count in enumerate(counts, start=1):
        for index in range(count):
            p = f"layer{layer}.{index}"
            stride = 2 if layer > 1 and index == 0 else 1
            if bottleneck:
                out = F.relu(bn(F.conv2d(x, state[f"{p}.conv1.weight"]), f"{p}.bn1"))
                out = F.relu(bn(F.conv2d(out, state[f"{p}.conv2.weight"], stride=stride, padding=1), f"{p}.bn2"))
                out = bn(F.conv2d(out, state[f"{p}.conv3.weight"]), f"{p}.bn3")
            else:
                out = F.relu(bn(F.conv2d(x, state[f"{p}.conv1.weight"], stride=stride, padding=1), f"{p}.bn1"))
                out = bn(F.conv2d(out, state[f"{p}.conv2.weight"], padding=1), f"{p}.bn2")
            if f"{p}.downsample.0.weight" in state:
                x = bn(F.conv2d(x, state[f"{p}.downsample.0.weight"], stride=stride), f"{p}.downsample.1")
            x = F.relu(out + x)
    return x


def randomize_batchnorm(module, seed):
    generator = torch.Generator().manual_seed(seed)
    for bn in module.modules():
        if isinstance(bn, torch.nn.BatchNorm2d):
            bn.running_mean.copy_(torch.randn(bn.num_features, generator=generator))
            bn.running_var.copy_(0.5 + torch.rand(bn.num_features, generator=generator))
            bn.weight.data.copy_(0.5 + torch.rand(bn.num_features, generator=generator))
            bn.bias.data.copy_(torch.randn(bn.num_features, generator=generator))


def test_output_shapes():
    torch.manual_seed(0)
    assert INPUT_SIZE == (228, 304) and OUTPUT_SIZE == (128, 160)
    assert {d: ResNetEncoder(d).out_channels for d in (18, 34, 50)} == {18: 512, 34: 512, 50: 2048}
    with torch.no_grad():
        assert FCRN(50).eval()(torch.randn(1, 3, *INPUT_SIZE)).shape == (1, 1, *OUTPUT_SIZE)
        model = FCRN(18).eval()
        depth = model(torch.randn(2, 3, *INPUT_SIZE))
        assert depth.shape == (2, 1, *OUTPUT_SIZE) and (depth >= 0).all()
        # general rule: 16 * ceil(size / 32)
        assert model(torch.randn(1, 3, 65, 97)).shape == (1, 1, 48, 64)
        assert ResNetEncoder(18)(torch.randn(1, 3, 65, 97)).shape == (1, 512, 3, 4)
    config = FCRN(18, fast_upprojection=False, dropout=0.25).config()
    assert json.loads(json.dumps(config)) == config
    assert config == {
        "resnet_depth": 18,
        "fast_upprojection": False,
        "dropout": 0.25,
        "signed": False,
        "view_slopes": False,
        "input_size": [228, 304],
        "output_size": [128, 160],
    }


def test_bad_arguments():
    with pytest.raises(ValueError, match="resnet depth"):
        ResNetEncoder(101)
    with pytest.raises(ValueError, match="dropout"):
        FCRN(18, dropout=1.0)
    model = FCRN(18)
    with pytest.raises(ValueError, match=r"\(n, 3, H, W\)"):
        model(torch.zeros(1, 4, 64, 64))
    with pytest.raises(ValueError, match=r"\(n, 3, H, W\)"):
        model(torch.zeros(3, 64, 64))
    with pytest.raises(ValueError, match="floating"):
        model(torch.zeros(1, 3, 64, 64, dtype=torch.uint8))
    with pytest.raises(ValueError, match=r"\(n, 16, H, W\)"):
        UpProjection(16, 8)(torch.zeros(1, 8, 4, 4))


def test_torchvision_layout_counts():
    # resnet18: stem conv + bn (1 + 5), 8 basic blocks of 2 convs + 2 bns (12 each),
    # 3 downsamples (layer2..4, 6 each), fc (2): 6 + 96 + 18 + 2 = 122, of which 1 + 16 + 3 = 20 num_batches_tracked.
    # resnet50: 6 + 16 bottlenecks * 18 + 4 downsamples * 6 + 2 = 320, of which 1 + 48 + 4 = 53 num_batches_tracked.
    for depth, total, tracked in ((18, 122, 20), (50, 320, 53)):
        layout = torchvision_layout(depth)
        assert len(layout) == total
        assert sum(k.endswith("num_batches_tracked") for k in layout) == tracked
    assert "layer1.0.downsample.0.weight" in torchvision_layout(50)
    assert "layer1.0.downsample.0.weight" not in torchvision_layout(18)
    assert "layer2.0.downsample.0.weight" in torchvision_layout(18)
    assert {d: (block.expansion == 4, counts) for d, (block, counts) in ARCHITECTURES.items()} == TORCHVISION
    for depth in (18, 34, 50):
        encoder = ResNetEncoder(depth)
        expected = {k: v for k, v in torchvision_layout(depth).items() if not k.startswith("fc.")}
        assert {k: tuple(v.shape) for k, v in encoder.state_dict().items()} == expected
        result = encoder.load_state_dict(fake_torchvision_state_dict(depth, seed=depth), strict=False)
        assert result.missing_keys == [] and sorted(result.unexpected_keys) == ["fc.bias", "fc.weight"]


@pytest.mark.parametrize("depth", [18, 50])
def test_load_torchvision_weights(depth):
    state = fake_torchvision_state_dict(depth, seed=1)
    x = torch.randn(2, 3, 64, 96, generator=torch.Generator().manual_seed(2))
    torch.manual_seed(3)
    first, second = ResNetEncoder(depth).eval(), ResNetEncoder(depth).eval()
    with torch.no_grad():
        untrained = first(x)
        assert first.load_torchvision_state_dict(state) == ["fc.bias", "fc.weight"]
        # old checkpoints (before BatchNorm's num_batches_tracked) load too
        second.load_torchvision_state_dict({k: v for k, v in state.items() if not k.endswith("num_batches_tracked")})
        loaded = first(x)
        assert loaded.shape == (2, first.out_channels, 2, 3)
        assert not torch.allclose(loaded, untrained)
        torch.testing.assert_close(second(x), loaded)
        torch.testing.assert_close(loaded, reference_resnet_features(state, depth, x), rtol=1e-4, atol=1e-4)
    own = first.state_dict()
    assert all(torch.equal(own[k], v) for k, v in state.items() if not k.startswith("fc."))
    fcrn = FCRN(depth)
    fcrn.encoder.load_torchvision_state_dict(state)
    assert torch.equal(fcrn.encoder.conv1.weight, state["conv1.weight"])


def test_load_torchvision_rejects_wrong_weights():
    encoder = ResNetEncoder(18)
    state = fake_torchvision_state_dict(18, seed=4)
    with pytest.raises(ValueError, match="layer4.1.conv2.weight"):
        encoder.load_torchvision_state_dict({k: v for k, v in state.items() if k != "layer4.1.conv2.weight"})
    with pytest.raises(ValueError, match="shape mismatch.*conv1.weight"):
        encoder.load_torchvision_state_dict({**state, "conv1.weight": torch.zeros(64, 3, 3, 3)})
    with pytest.raises(ValueError, match="unexpected"):
        encoder.load_torchvision_state_dict(fake_torchvision_state_dict(50, seed=4))
    with pytest.raises(ValueError, match="missing"):
        ResNetEncoder(34).load_torchvision_state_dict(state)


@pytest.mark.parametrize("size", [(5, 7), (6, 8), (1, 1)])
def test_fast_upprojection_matches_upprojection(size):
    torch.manual_seed(5)
    slow, fast = UpProjection(12, 6), FastUpProjection(12, 6)
    randomize_batchnorm(slow, seed=6)
    fast.load_state_dict(slow.state_dict())
    assert list(fast.state_dict()) == list(slow.state_dict())
    slow.eval()
    fast.eval()
    x = torch.randn(3, 12, *size)
    with torch.no_grad():
        expected = slow(x)
        assert expected.shape == (3, 6, 2 * size[0], 2 * size[1])
        torch.testing.assert_close(fast(x), expected, rtol=1e-5, atol=1e-5)
    # both branches' pre-BN 5x5 convolutions agree too (the part the fast form replaces)
    for got, want in zip(fast.up_convolve(x), slow.up_convolve(x)):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    # and a whole network moves between the two forms
    slow_net, fast_net = FCRN(18, fast_upprojection=False).eval(), FCRN(18).eval()
    randomize_batchnorm(slow_net.decoder, seed=7)
    fast_net.load_state_dict(slow_net.state_dict())
    image = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        torch.testing.assert_close(fast_net(image), slow_net(image), rtol=1e-4, atol=1e-5)


def test_berhu_hand_computed():
    target = torch.tensor([1.0, 2.0, 3.0, 4.0])
    prediction = (target + torch.tensor([0.1, -0.5, 1.0, 2.0])).requires_grad_()
    # max |r| = 2, c = 0.4; only 0.1 <= c stays linear
    expected = (0.1 + (0.25 + 0.16) / 0.8 + (1.0 + 0.16) / 0.8 + (4.0 + 0.16) / 0.8) / 4
    loss = berhu_loss(prediction, target)
    assert loss.item() == pytest.approx(expected, rel=1e-6)
    loss.backward()
    # d/dr: sign(r) for |r| <= c, r / c above; mean over 4
    torch.testing.assert_close(prediction.grad, torch.tensor([1.0, -0.5 / 0.4, 1.0 / 0.4, 2.0 / 0.4]) / 4)
    assert berhu_loss(prediction, target, c_fraction=1.0).item() == pytest.approx((0.1 + 0.5 + 1.0 + 2.0) / 4, rel=1e-6)


def test_berhu_masking_and_edge_cases():
    residual = torch.tensor([0.1, -0.5, 1.0, 2.0])
    expected = berhu_loss(residual + 5.0, torch.full((4,), 5.0)).item()
    # invalid pixels (NaN, zero, masked out) do not count, even with huge residuals
    target = torch.tensor([[5.0, 5.0, float("nan"), 5.0, 0.0, 5.0, 5.0]])
    prediction = torch.tensor([[5.1, 4.5, 100.0, 6.0, 100.0, 7.0, 100.0]], requires_grad=True)
    valid = torch.tensor([[True, True, True, True, False, True, False]])
    loss = berhu_loss(prediction, target, valid)
    assert loss.item() == pytest.approx(expected, rel=1e-6)
    loss.backward()
    assert torch.isfinite(prediction.grad).all() and prediction.grad[0, [2, 4, 6]].eq(0).all()
    # default mask: finite and > 0
    assert berhu_loss(prediction[:, :6], target[:, :6]).item() == pytest.approx(expected, rel=1e-6)
    # (n, H, W) target against (n, 1, H, W) prediction; constant residual 0.5 > c = 0.1
    depth = torch.rand(2, 4, 5) + 1
    assert berhu_loss(depth.unsqueeze(1) + 0.5, depth).item() == pytest.approx((0.25 + 0.01) / 0.2, rel=1e-5)
    # nothing valid: a zero that still back-propagates
    prediction = torch.ones(2, 1, 3, 3, requires_grad=True)
    loss = berhu_loss(prediction, torch.full((2, 1, 3, 3), float("nan")))
    assert loss.item() == 0.0
    loss.backward()
    assert prediction.grad.eq(0).all()
    # perfect prediction: c == 0 is guarded
    prediction = torch.ones(5, requires_grad=True)
    loss = berhu_loss(prediction, torch.ones(5))
    loss.backward()
    assert loss.item() == 0.0 and torch.isfinite(prediction.grad).all()
    with pytest.raises(ValueError, match="shape"):
        berhu_loss(torch.zeros(2, 1, 4, 4), torch.zeros(2, 1, 4, 5))
    with pytest.raises(ValueError, match="bool mask"):
        berhu_loss(torch.zeros(4), torch.ones(4), torch.ones(4))


def test_normalize_image():
    pixels = torch.tensor([0, 128, 255], dtype=torch.uint8).view(1, 3, 1, 1).expand(2, 3, 4, 5)
    normalized = normalize_image(pixels)
    mean, std = torch.tensor([0.485, 0.456, 0.406]), torch.tensor([0.229, 0.224, 0.225])
    expected = ((torch.tensor([0.0, 128.0, 255.0]) / 255 - mean) / std).view(1, 3, 1, 1).expand(2, 3, 4, 5)
    assert normalized.dtype == torch.float32
    torch.testing.assert_close(normalized, expected)
    torch.testing.assert_close(normalize_image(pixels.double() / 255), expected)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        normalize_image(pixels.float())
    with pytest.raises(ValueError, match=r"\(n, 3, H, W\)"):
        normalize_image(pixels[:, :1])


def test_state_dict_round_trip(tmp_path):
    torch.manual_seed(8)
    model = FCRN(18)
    randomize_batchnorm(model, seed=9)
    torch.save({"config": model.config(), "state_dict": model.state_dict()}, tmp_path / "fcrn.pt")
    saved = torch.load(tmp_path / "fcrn.pt", weights_only=True)
    config = saved["config"]
    fresh = FCRN(config["resnet_depth"], config["fast_upprojection"], config["dropout"])
    fresh.load_state_dict(saved["state_dict"])
    x = torch.randn(2, 3, 96, 128)
    with torch.no_grad():
        assert torch.equal(fresh.eval()(x), model.eval()(x))


def test_tiny_model_overfits():
    torch.manual_seed(0)
    model = FCRN(18, dropout=0.0).train()
    images = torch.randn(2, 3, 32, 64)
    rows, cols = torch.meshgrid(torch.linspace(0, 1, 16), torch.linspace(0, 1, 32), indexing="ij")
    phase = torch.arange(2.0).view(2, 1, 1, 1)
    target = 3.0 + 1.5 * torch.sin(2 * cols + phase) * torch.cos(3 * rows - phase) + 2 * rows  # metres
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(60):
        optimizer.zero_grad()
        loss = berhu_loss(model(images), target)
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    # measured with this seed: about 8.6 -> 0.26 (33x); 13x-56x over seeds 0-5
    assert losses[-1] < losses[0] / 10, losses
