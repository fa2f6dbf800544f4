"""FCRN-Depth (Laina et al. 2016, "Deeper Depth Prediction with Fully Convolutional Residual Networks").

A ResNet encoder (torchvision parameter names, so ImageNet weights saved by
torchvision load directly), a 1x1 reduction, four up-projection blocks and a
3x3 prediction conv. Images are ``(n, 3, H, W)`` float tensors normalised by
:func:`normalize_image`; depth is ``(n, 1, H', W')`` in metres, positive. A relief model may also
see how obliquely its camera looks at each pixel (``view_slopes``: two more input channels,
:func:`facade3d.synth.relief.view_slopes`; :func:`normalize_input` leaves them as they are).

The network takes the paper's 228x304 (height x width) input and predicts
a 128x160 depth map; any size works, giving ``16*ceil(H/32) x 16*ceil(W/32)``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import torch
import torch.nn.functional as F
from torch import nn

log = logging.getLogger(__name__)

INPUT_SIZE = (228, 304)


STRIDE = 32  # the encoder's five halvings


def aligned_size(size: tuple[int, int]) -> tuple[int, int]:
    """``size`` (height, width) rounded up to multiples of the encoder's stride: FCRN's output for an
    input of this size is exactly half of it, pixel for pixel."""
    return tuple(STRIDE * -(-n // STRIDE) for n in size)


def output_size(input_size: tuple[int, int]) -> tuple[int, int]:
    """(height, width) of the depth FCRN predicts for an input of ``input_size``: 16 * ceil(n / 32) each."""
    return tuple(n // 2 for n in aligned_size(input_size))


OUTPUT_SIZE = output_size(INPUT_SIZE)

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _check_images(x: torch.Tensor, channels: int, what: str, floating: bool = True) -> None:
    """Raise ValueError unless ``x`` is an ``(n, channels, H, W)`` tensor (of floating dtype if ``floating``)."""
    if not isinstance(x, torch.Tensor) or x.dim() != 4 or x.shape[1] != channels:
        shape = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
        raise ValueError(f"{what} expects (n, {channels}, H, W), got {shape}")
    if floating and not x.is_floating_point():
        raise ValueError(f"{what} expects a floating tensor, got {x.dtype} (see normalize_image)")


class BasicBlock(nn.Module):
    """torchvision's ResNet-18/34 block: 3x3 conv -> BN -> ReLU -> 3x3 conv -> BN, plus shortcut, ReLU."""

    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class Bottleneck(nn.Module):
    """torchvision's ResNet-50 block (stride on the 3x3 conv): 1x1 -> 3x3 -> 1x1 (x4 channels), shortcut, ReLU."""

    expansion = 4

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, planes * self.expansion, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * self.expansion)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.relu(out + identity)


# resnet depth -> (block type, blocks in layer1..layer4), as torchvision.models.resnet
ARCHITECTURES = {
    18: (BasicBlock, (2, 2, 2, 2)),
    34: (BasicBlock, (3, 4, 6, 3)),
    50: (Bottleneck, (3, 4, 6, 3)),
}


class ResNetEncoder(nn.Module):
    """ResNet-18/34/50 without avgpool/fc, with torchvision's parameter names.

    forward: ``(n, 3, H, W)`` normalised images -> ``(n, out_channels, ceil(H/32), ceil(W/32))``.
    Each of the five stride-2 stages (7x7/2 pad 3 conv, 3x3/2 pad 1 max-pool,
    first blocks of layer2..layer4) maps a size n to floor((n-1)/2)+1 = ceil(n/2).
    """

    def __init__(self, depth: int = 50, in_channels: int = 3):
        super().__init__()
        if depth not in ARCHITECTURES:
            raise ValueError(f"resnet depth must be one of {sorted(ARCHITECTURES)}, got {depth}")
        block, counts = ARCHITECTURES[depth]
        self.depth = depth
        self.in_channels = int(in_channels)
        self.conv1 = nn.Conv2d(self.in_channels, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        inplanes = 64
        for index, (planes, count) in enumerate(zip((64, 128, 256, 512), counts), start=1):
            stride = 1 if index == 1 else 2
            downsample = None
            if stride != 1 or inplanes != planes * block.expansion:
                downsample = nn.Sequential(
                    nn.Conv2d(inplanes, planes * block.expansion, 1, stride=stride, bias=False),
                    nn.BatchNorm2d(planes * block.expansion),
                )
            blocks = [block(inplanes, planes, stride, downsample)]
            inplanes = planes * block.expansion
            blocks += [block(inplanes, planes) for _ in range(count - 1)]
            setattr(self, f"layer{index}", nn.Sequential(*blocks))
        self.out_channels = inplanes
        for module in self.modules():
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_images(x, self.in_channels, "ResNetEncoder")
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer4(self.layer3(self.layer2(self.layer1(x))))

    def load_torchvision_state_dict(self, state_dict: Mapping[str, torch.Tensor]) -> list[str]:
        """Load a torchvision ``resnet{depth}`` state dict; return the ignored ``fc.*`` keys.

        BatchNorm ``num_batches_tracked`` may be absent (pre-0.4.1 checkpoints).
        Raises ValueError listing missing, unexpected or shape-mismatched keys.
        """
        ignored = sorted(k for k in state_dict if k.startswith("fc."))
        weights = {k: v for k, v in state_dict.items() if not k.startswith("fc.")}
        own = self.state_dict()
        missing = sorted(k for k in own if k not in weights and not k.endswith("num_batches_tracked"))
        unexpected = sorted(k for k in weights if k not in own)
        mismatched = sorted(
            f"{k}: {tuple(weights[k].shape)} != {tuple(own[k].shape)}"
            for k in weights
            if k in own and tuple(weights[k].shape) != tuple(own[k].shape)
        )
        if missing or unexpected or mismatched:
            raise ValueError(
                f"not a torchvision resnet{self.depth} state dict: missing {missing}, unexpected {unexpected}, shape mismatch {mismatched}"
            )
        self.load_state_dict(weights)
        log.info("loaded %d resnet%d tensors, ignored %s", len(weights), self.depth, ignored)
        return ignored


def unpool(x: torch.Tensor) -> torch.Tensor:
    """2x unpooling: ``(n, c, h, w)`` -> ``(n, c, 2h, 2w)``, each value in the top-left of its 2x2 cell, zeros elsewhere."""
    n, c, h, w = x.shape
    out = x.new_zeros((n, c, 2 * h, 2 * w))
    out[:, :, 0::2, 0::2] = x
    return out


class UpProjection(nn.Module):
    """Laina et al. up-projection: ``(n, in, h, w)`` -> ``(n, out, 2h, 2w)``.

    Unpool, then main branch 5x5 conv -> BN -> ReLU -> 3x3 conv -> BN and
    projection branch 5x5 conv -> BN; sum, ReLU. Convs carry no bias (BN follows).
    """

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.conv1 = nn.Conv2d(in_channels, out_channels, 5, padding=2, bias=False)
        self.bn1 = nn.BatchNorm2d(out_channels)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_channels)
        self.proj_conv = nn.Conv2d(in_channels, out_channels, 5, padding=2, bias=False)
        self.proj_bn = nn.BatchNorm2d(out_channels)
        self.relu = nn.ReLU(inplace=True)

    def up_convolve(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Unpool ``x`` and apply both 5x5 convs: (main, projection), each ``(n, out, 2h, 2w)``."""
        up = unpool(x)
        return self.conv1(up), self.proj_conv(up)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_images(x, self.in_channels, type(self).__name__)
        main, projection = self.up_convolve(x)
        main = self.bn2(self.conv2(self.relu(self.bn1(main))))
        return self.relu(main + self.proj_bn(projection))


class FastUpProjection(UpProjection):
    """:class:`UpProjection` with Laina et al.'s fast up-convolution; same parameters, same output.

    After unpooling, output pixel (2i+r, 2j+s) of a 5x5 conv only sees input
    pixels, so it equals a conv of the un-upsampled input with the kernel taps
    ``[r::2, s::2]``: 3x3 (r=s=0), 3x2, 2x3 and 2x2, padded to line up. The four
    results are interleaved with pixel_shuffle; both branches run as one conv each.
    """

    # output phase (r, s) -> F.pad (left, right, top, bottom): even phases see input i-1..i+1, odd ones i..i+1
    PHASE_PADDING = {(0, 0): (1, 1, 1, 1), (0, 1): (0, 1, 1, 1), (1, 0): (1, 1, 0, 1), (1, 1): (0, 1, 0, 1)}

    def up_convolve(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n, _, h, w = x.shape
        weight = torch.cat([self.conv1.weight, self.proj_conv.weight])
        phases = [F.conv2d(F.pad(x, padding), weight[:, :, r::2, s::2]) for (r, s), padding in self.PHASE_PADDING.items()]
        out = F.pixel_shuffle(torch.stack(phases, dim=2).reshape(n, -1, h, w), 2)
        return out[:, : self.out_channels], out[:, self.out_channels :]


class FCRN(nn.Module):
    """FCRN-Depth: ``(n, 3, H, W)`` normalised images -> ``(n, 1, 16*ceil(H/32), 16*ceil(W/32))`` depth, metres.

    ResNet encoder -> 1x1 conv to half its channels (1024 for resnet50, 256 for
    18/34) + BN -> four up-projections halving channels -> dropout -> 3x3 conv
    to 1 channel -> ReLU (``signed``: no ReLU, for relief, which is negative where the façade
    stands proud). ``view_slopes``: the input has two more channels, the camera's view slopes
    (``(n, 5, H, W)``, :func:`normalize_input`). Size arithmetic for the paper's input: the encoder's
    five ceil-halvings take 228 -> 114 -> 57 -> 29 -> 15 -> 8 and
    304 -> 152 -> 76 -> 38 -> 19 -> 10; four 2x up-projections take 8x10 to
    128x160 exactly, so nothing is cropped or interpolated.
    """

    def __init__(
        self, resnet_depth: int = 50, fast_upprojection: bool = True, dropout: float = 0.5, signed: bool = False, view_slopes: bool = False
    ):
        super().__init__()
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self.resnet_depth = resnet_depth
        self.fast_upprojection = bool(fast_upprojection)
        self.dropout_p = float(dropout)
        self.signed = bool(signed)
        self.view_slopes = bool(view_slopes)
        self.encoder = ResNetEncoder(resnet_depth, self.input_channels)
        channels = self.encoder.out_channels // 2
        self.reduce = nn.Sequential(nn.Conv2d(self.encoder.out_channels, channels, 1, bias=False), nn.BatchNorm2d(channels))
        block = FastUpProjection if self.fast_upprojection else UpProjection
        self.decoder = nn.Sequential(*(block(channels >> k, channels >> (k + 1)) for k in range(4)))
        self.dropout = nn.Dropout(dropout)
        self.predict = nn.Conv2d(channels >> 4, 1, 3, padding=1)
        self.relu = nn.ReLU()

    @property
    def input_channels(self) -> int:
        """3 (the image) or 5 (the image and its view slopes)."""
        return 5 if self.view_slopes else 3

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_images(x, self.input_channels, "FCRN")
        features = self.decoder(self.reduce(self.encoder(x)))
        prediction = self.predict(self.dropout(features))
        return prediction if self.signed else self.relu(prediction)

    def config(self) -> dict:
        """JSON-serialisable architecture description (sizes as [height, width] lists)."""
        return {
            "resnet_depth": self.resnet_depth,
            "fast_upprojection": self.fast_upprojection,
            "dropout": self.dropout_p,
            "signed": self.signed,
            "view_slopes": self.view_slopes,
            "input_size": list(INPUT_SIZE),
            "output_size": list(OUTPUT_SIZE),
        }


def berhu_loss(prediction: torch.Tensor, target: torch.Tensor, valid: torch.Tensor | None = None, c_fraction: float = 0.2) -> torch.Tensor:
    """Reverse Huber loss, mean over valid pixels; a 0-d tensor.

    prediction, target : same shape, metres; a ``(n, H, W)`` target is matched to a ``(n, 1, H, W)`` prediction
    valid : bool mask like target; None means finite and > 0. NaN targets never count.
    Per pixel ``|r|`` if ``|r| <= c`` else ``(r^2 + c^2) / (2c)``, r = prediction - target,
    c = c_fraction * max |r| over the batch's valid pixels (no gradient through c).
    """
    if target.dim() == prediction.dim() - 1 and prediction.dim() == 4 and prediction.shape[1] == 1:
        target = target.unsqueeze(1)
        valid = None if valid is None else valid.unsqueeze(1)
    if target.shape != prediction.shape:
        raise ValueError(f"prediction {tuple(prediction.shape)} and target {tuple(target.shape)} differ in shape")
    if valid is None:
        valid = torch.isfinite(target) & (target > 0)
    elif valid.shape != target.shape or valid.dtype != torch.bool:
        raise ValueError(f"valid must be a bool mask of shape {tuple(target.shape)}, got {valid.dtype} {tuple(valid.shape)}")
    else:
        valid = valid & torch.isfinite(target)
    residual = prediction[valid] - target[valid]
    if residual.numel() == 0:
        return residual.sum()
    magnitude = residual.abs()
    c = (c_fraction * magnitude.max()).detach().clamp_min(torch.finfo(residual.dtype).tiny)
    return torch.where(magnitude <= c, magnitude, (residual**2 + c**2) / (2 * c)).mean()


def normalize_image(images: torch.Tensor) -> torch.Tensor:
    """``(n, 3, H, W)`` uint8 (0-255) or float in [0, 1] -> float32 normalised by ImageNet mean/std."""
    _check_images(images, 3, "normalize_image", floating=False)
    if images.is_floating_point():
        if images.numel() and (images.min() < 0 or images.max() > 1):
            raise ValueError("float images must be in [0, 1]; pass uint8 or divide by 255")
        images = images.float()
    else:
        images = images.float() / 255.0
    mean = images.new_tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
    std = images.new_tensor(IMAGENET_STD).view(1, 3, 1, 1)
    return (images - mean) / std


def normalize_input(inputs: torch.Tensor) -> torch.Tensor:
    """``(n, 3 + k, H, W)``: the image channels as :func:`normalize_image` does, the k others (view slopes) as they are."""
    if not isinstance(inputs, torch.Tensor) or inputs.dim() != 4 or inputs.shape[1] < 3:
        raise ValueError(f"normalize_input expects (n, 3 + k, H, W), got {tuple(getattr(inputs, 'shape', ()))}")
    image = normalize_image(inputs[:, :3])
    return image if inputs.shape[1] == 3 else torch.cat([image, inputs[:, 3:].float()], dim=1)
