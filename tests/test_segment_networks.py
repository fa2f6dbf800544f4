"""Pix2Pix networks: the reference's unet_256 key layout, shapes, PatchGAN, palette mapping, class mapping, metrics."""

import math

import numpy as np
import pytest
import torch

from facade3d.classes import CMP, ETRIMS, FACADE, RUEMONGE, scheme_table, to_facade_classes, to_scheme
from facade3d.errors import InputError
from facade3d.segment.metrics import confusion_matrix, scores
from facade3d.segment.network import load_segmenter, predict_labels
from facade3d.segment.pix2pix import GANLoss, NLayerDiscriminator, UnetGenerator, nearest_palette, palette_targets, to_unit_range

# State dict of junyanz/pytorch-CycleGAN-and-pix2pix models/networks.py, define_G(3, 3, 64, "unet_256", norm="batch"),
# written out from its UnetGenerator / UnetSkipConnectionBlock code (outermost [downconv, submodule, uprelu, upconv, tanh];
# middle [downrelu, downconv, downnorm, submodule, uprelu, upconv, upnorm(, dropout)]; innermost
# [downrelu, downconv, uprelu, upconv, upnorm]; bias only on the outermost upconv): "name:shape;" in state-dict order.
REFERENCE_UNET_256 = (
    "model.model.0.weight:64x3x4x4;model.model.1.model.1.weight:128x64x4x4;model.model.1.model.2.weight:128;model.model.1.model.2.bias:128;"
    "model.model.1.model.2.running_mean:128;model.model.1.model.2.running_var:128;model.model.1.model.2.num_batches_tracked:;model.model.1.model.3.model.1.weight:256x128x4x4;"
    "model.model.1.model.3.model.2.weight:256;model.model.1.model.3.model.2.bias:256;model.model.1.model.3.model.2.running_mean:256;model.model.1.model.3.model.2.running_var:256;"
    "model.model.1.model.3.model.2.num_batches_tracked:;model.model.1.model.3.model.3.model.1.weight:512x256x4x4;model.model.1.model.3.model.3.model.2.weight:512;model.model.1.model.3.model.3.model.2.bias:512;"
    "model.model.1.model.3.model.3.model.2.running_mean:512;model.model.1.model.3.model.3.model.2.running_var:512;model.model.1.model.3.model.3.model.2.num_batches_tracked:;model.model.1.model.3.model.3.model.3.model.1.weight:512x512x4x4;"
    "model.model.1.model.3.model.3.model.3.model.2.weight:512;model.model.1.model.3.model.3.model.3.model.2.bias:512;model.model.1.model.3.model.3.model.3.model.2.running_mean:512;model.model.1.model.3.model.3.model.3.model.2.running_var:512;"
    "model.model.1.model.3.model.3.model.3.model.2.num_batches_tracked:;model.model.1.model.3.model.3.model.3.model.3.model.1.weight:512x512x4x4;model.model.1.model.3.model.3.model.3.model.3.model.2.weight:512;model.model.1.model.3.model.3.model.3.model.3.model.2.bias:512;"
    "model.model.1.model.3.model.3.model.3.model.3.model.2.running_mean:512;model.model.1.model.3.model.3.model.3.model.3.model.2.running_var:512;model.model.1.model.3.model.3.model.3.model.3.model.2.num_batches_tracked:;model.model.1.model.3.model.3.model.3.model.3.model.3.model.1.weight:512x512x4x4;"
    "model.model.1.model.3.model.3.model.3.model.3.model.3.model.2.weight:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.2.bias:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.2.running_mean:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.2.running_var:512;"
    "model.model.1.model.3.model.3.model.3.model.3.model.3.model.2.num_batches_tracked:;model.model.1.model.3.model.3.model.3.model.3.model.3.model.3.model.1.weight:512x512x4x4;model.model.1.model.3.model.3.model.3.model.3.model.3.model.3.model.3.weight:512x512x4x4;model.model.1.model.3.model.3.model.3.model.3.model.3.model.3.model.4.weight:512;"
    "model.model.1.model.3.model.3.model.3.model.3.model.3.model.3.model.4.bias:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.3.model.4.running_mean:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.3.model.4.running_var:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.3.model.4.num_batches_tracked:;"
    "model.model.1.model.3.model.3.model.3.model.3.model.3.model.5.weight:1024x512x4x4;model.model.1.model.3.model.3.model.3.model.3.model.3.model.6.weight:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.6.bias:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.6.running_mean:512;"
    "model.model.1.model.3.model.3.model.3.model.3.model.3.model.6.running_var:512;model.model.1.model.3.model.3.model.3.model.3.model.3.model.6.num_batches_tracked:;model.model.1.model.3.model.3.model.3.model.3.model.5.weight:1024x512x4x4;model.model.1.model.3.model.3.model.3.model.3.model.6.weight:512;"
    "model.model.1.model.3.model.3.model.3.model.3.model.6.bias:512;model.model.1.model.3.model.3.model.3.model.3.model.6.running_mean:512;model.model.1.model.3.model.3.model.3.model.3.model.6.running_var:512;model.model.1.model.3.model.3.model.3.model.3.model.6.num_batches_tracked:;"
    "model.model.1.model.3.model.3.model.3.model.5.weight:1024x512x4x4;model.model.1.model.3.model.3.model.3.model.6.weight:512;model.model.1.model.3.model.3.model.3.model.6.bias:512;model.model.1.model.3.model.3.model.3.model.6.running_mean:512;"
    "model.model.1.model.3.model.3.model.3.model.6.running_var:512;model.model.1.model.3.model.3.model.3.model.6.num_batches_tracked:;model.model.1.model.3.model.3.model.5.weight:1024x256x4x4;model.model.1.model.3.model.3.model.6.weight:256;"
    "model.model.1.model.3.model.3.model.6.bias:256;model.model.1.model.3.model.3.model.6.running_mean:256;model.model.1.model.3.model.3.model.6.running_var:256;model.model.1.model.3.model.3.model.6.num_batches_tracked:;"
    "model.model.1.model.3.model.5.weight:512x128x4x4;model.model.1.model.3.model.6.weight:128;model.model.1.model.3.model.6.bias:128;model.model.1.model.3.model.6.running_mean:128;"
    "model.model.1.model.3.model.6.running_var:128;model.model.1.model.3.model.6.num_batches_tracked:;model.model.1.model.5.weight:256x64x4x4;model.model.1.model.6.weight:64;"
    "model.model.1.model.6.bias:64;model.model.1.model.6.running_mean:64;model.model.1.model.6.running_var:64;model.model.1.model.6.num_batches_tracked:;"
    "model.model.3.weight:128x3x4x4;model.model.3.bias:3;"
)
REFERENCE_PARAMETERS = 54_413_955  # learnable parameters of unet_256, ngf 64, 3 -> 3 channels


pytestmark = pytest.mark.usefixtures("one_thread")


def reference_layout(ngf: int = 64) -> list[tuple[str, tuple[int, ...]]]:
    """The reference's keys and shapes, scaled from ngf 64 to ``ngf`` (widths are multiples of 64; kernels 4, colours 3)."""
    entries = []
    for item in REFERENCE_UNET_256.rstrip(";").split(";"):
        name, shape = item.split(":")
        dims = tuple(int(d) for d in shape.split("x")) if shape else ()
        entries.append((name, tuple(d * ngf // 64 if d >= 64 else d for d in dims)))
    return entries


def test_generator_has_the_reference_key_layout_and_parameter_count():
    with torch.device("meta"):
        generator = UnetGenerator(3, 3, 8, 64)
    layout = reference_layout()
    assert len(layout) == 82 and layout[0][0] == "model.model.0.weight" and layout[-1] == ("model.model.3.bias", (3,))
    assert [(k, tuple(v.shape)) for k, v in generator.state_dict().items()] == layout
    assert sum(p.numel() for p in generator.parameters()) == REFERENCE_PARAMETERS
    learnable = sum(math.prod(s) for k, s in layout if not k.endswith(("running_mean", "running_var", "num_batches_tracked")))
    assert learnable == REFERENCE_PARAMETERS
    dropouts = [name for name, m in generator.named_modules() if isinstance(m, torch.nn.Dropout)]
    deepest = "model.model.1.model.3.model.3.model.3.model.3.model.3"  # the block around the innermost one
    assert set(dropouts) == {deepest[:-16] + ".model.7", deepest[:-8] + ".model.7", deepest + ".model.7"}  # and its two outer neighbours
    assert (
        isinstance(generator.get_submodule(deepest + ".model.3"), type(generator.model))
        and generator.get_submodule(deepest + ".model.3").model[0].inplace
    )
    assert all(m.p == 0.5 for m in generator.modules() if isinstance(m, torch.nn.Dropout))


@pytest.mark.parametrize("drop_counters", [False, True])
def test_a_reference_latest_net_G_file_loads(tmp_path, drop_counters):
    """A raw state dict with the reference's keys (ngf 4 here; files before torch 0.4 lack num_batches_tracked)."""
    torch.manual_seed(0)
    state = {
        k: (torch.tensor(7) if k.endswith("num_batches_tracked") else torch.randn(s))
        for k, s in reference_layout(4)
        if not (drop_counters and k.endswith("num_batches_tracked"))
    }
    state = {k: (v.abs() + 0.5 if k.endswith("running_var") else v) for k, v in state.items()}
    torch.save(state, tmp_path / "latest_net_G.pth")
    model, payload = load_segmenter(tmp_path / "latest_net_G.pth", device=torch.device("cpu"), reference=True)
    assert payload["architecture"]["ngf"] == 4 and payload["architecture"]["model"] == "pix2pix"
    loaded = model.generator.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in state.items())
    labels = predict_labels(model, np.zeros((40, 30, 3), np.uint8))
    assert labels.shape == (256, 256) and labels.dtype == np.uint8 and labels.max() < len(ETRIMS.names)
    with pytest.raises(InputError, match="not a facade3d-checkpoint/1 file"):
        load_segmenter(tmp_path / "latest_net_G.pth")  # only when the user says it is a reference file
    del state["model.model.1.model.1.weight"]
    torch.save(state, tmp_path / "broken.pth")
    with pytest.raises(InputError, match=r"not a reference unet_256.*missing \['model.model.1.model.1.weight'\]"):
        load_segmenter(tmp_path / "broken.pth", reference=True)


def test_forward_shapes_and_ranges():
    torch.manual_seed(0)
    x = torch.rand(2, 3, 256, 256) * 2 - 1
    colours = UnetGenerator(3, 3, 8, ngf=4).eval()(x)
    assert colours.shape == (2, 3, 256, 256) and colours.abs().max() <= 1
    logits = UnetGenerator(3, 9, 8, ngf=4, tanh=False).eval()(x)
    assert logits.shape == (2, 9, 256, 256) and isinstance(UnetGenerator(3, 3, 8, ngf=4).model.model[-1], torch.nn.Tanh)
    assert isinstance(UnetGenerator(3, 9, 8, ngf=4, tanh=False).model.model[-1], torch.nn.ConvTranspose2d)  # logits, no Tanh
    assert NLayerDiscriminator(6, ndf=4)(torch.cat([x, colours], 1)).shape == (2, 1, 30, 30)
    with pytest.raises(ValueError, match=r"input must be \(n, c, 256, 256\), got \(1, 3, 128, 128\)"):
        UnetGenerator(3, 3, 8, ngf=4)(torch.zeros(1, 3, 128, 128))


def test_patchgan_sees_70x70_patches():
    discriminator = NLayerDiscriminator(6, ndf=2).eval()
    x = torch.zeros(1, 6, 256, 256, requires_grad=True)
    discriminator(x)[0, 0, 15, 15].backward()
    rows, cols = np.nonzero(x.grad.abs().sum(dim=(0, 1)).numpy())
    assert rows.max() - rows.min() + 1 == 70 and cols.max() - cols.min() + 1 == 70


def test_gan_losses():
    logits = torch.tensor([[0.0, 2.0]])
    assert GANLoss("vanilla")(logits, True).item() == pytest.approx(np.mean([np.log(2), np.log(1 + np.exp(-2))]))
    assert GANLoss("lsgan")(logits, False).item() == pytest.approx(2.0)
    with pytest.raises(ValueError, match="gan_mode must be vanilla or lsgan"):
        GANLoss("wgangp")


def test_nearest_palette_colour():
    labels = torch.arange(len(ETRIMS.names)).reshape(1, 3, 3)
    targets = palette_targets(labels, ETRIMS)
    assert (
        targets.shape == (1, 3, 3, 3)
        and targets.min() == -1
        and torch.allclose(targets[0, :, 0, 1], to_unit_range(torch.tensor([128, 0, 0])))
    )
    assert torch.equal(nearest_palette(targets, ETRIMS), labels)
    noisy = (targets + 0.12 * torch.sign(torch.randn(targets.shape, generator=torch.Generator().manual_seed(1)))).clamp(-1, 1)
    assert torch.equal(nearest_palette(noisy, ETRIMS), labels)  # palette colours are >= 0.5 apart in [-1, 1] (road - building)
    window_ish = to_unit_range(torch.tensor([20.0, 10.0, 100.0])).reshape(1, 3, 1, 1)
    assert nearest_palette(window_ish, ETRIMS).item() == ETRIMS.index("window")


def test_cmp_and_ruemonge_onto_etrims():
    cmp = to_scheme(
        np.array([[CMP.index(n) for n in ("facade", "molding", "window", "blind", "door", "balcony", "shop", "background")]]), CMP, ETRIMS
    )
    assert [ETRIMS.names[i] for i in cmp[0]] == ["building", "building", "window", "window", "door", "various", "various", "various"]
    rue = to_scheme(np.array([RUEMONGE.index(n) for n in ("roof", "sky", "window", "shop")]), RUEMONGE, ETRIMS)
    assert [ETRIMS.names[i] for i in rue] == ["building", "sky", "window", "various"]
    assert np.array_equal(scheme_table(ETRIMS, ETRIMS), np.arange(9))
    # mapping onto eTRIMS first keeps the 3D stages' classes of every CMP and RueMonge class
    for scheme in (CMP, RUEMONGE):
        labels = np.arange(len(scheme.names))
        assert np.array_equal(to_facade_classes(to_scheme(labels, scheme, ETRIMS), ETRIMS), to_facade_classes(labels, scheme))
    with pytest.raises(ValueError, match="no mapping from scheme etrims to cmp"):
        to_scheme(np.zeros(2, np.uint8), ETRIMS, CMP)
    with pytest.raises(ValueError, match="label 13 outside scheme cmp"):
        to_scheme(np.array([13]), CMP, ETRIMS)
    assert to_scheme(np.array([ETRIMS.index("road")]), ETRIMS, FACADE).tolist() == [FACADE.index("ground")]


def test_metrics_on_a_known_confusion():
    truth = np.array([[1, 1, 1, 1], [8, 8, 3, 3]])
    prediction = np.array([[1, 1, 1, 8], [8, 8, 1, 6]])
    confusion = confusion_matrix(truth, prediction, 9)
    assert confusion[1, 1] == 3 and confusion[1, 8] == 1 and confusion[3, 1] == 1 and confusion[3, 6] == 1 and confusion.sum() == 8
    result = scores(confusion, ETRIMS)
    assert result["pixel_accuracy"] == pytest.approx(5 / 8)
    assert result["iou"]["building"] == pytest.approx(3 / 5) and result["iou"]["window"] == pytest.approx(2 / 3)
    assert result["iou"]["door"] == 0.0 and result["iou"]["sky"] == 0.0 and result["iou"]["car"] is None
    assert result["mean_iou"] == pytest.approx((3 / 5 + 2 / 3 + 0.0) / 3)  # classes in the truth only
    assert result["pixels"]["door"] == 2
    with pytest.raises(ValueError, match="differ in shape"):
        confusion_matrix(truth, prediction[:1], 9)
    with pytest.raises(ValueError, match=r"labels outside 0..8"):
        confusion_matrix(np.array([9]), np.array([0]), 9)
