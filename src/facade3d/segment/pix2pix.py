"""Pix2Pix networks (Isola et al. 2017) with the reference implementation's module layout.

The generator is ``unet_256`` of junyanz/pytorch-CycleGAN-and-pix2pix
(``models/networks.py``: ``UnetGenerator`` -> ``model`` = nested
``UnetSkipConnectionBlock`` s, each with a ``model`` Sequential), batch norm, so
its state-dict keys (``model.model.0.weight``, ``model.model.1.model.3.weight``, ...)
are those of the reference's ``latest_net_G.pth`` (netG=unet_256, norm=batch) and
such a file loads unchanged. The discriminator is the reference's 70x70 PatchGAN
(``NLayerDiscriminator``, n_layers=3) on (input, output) pairs.

Tensors: images (n, 3, 256, 256) float32 in [-1, 1] (the reference's
``Normalize((0.5,) * 3, (0.5,) * 3)``); pix2pix targets are the class palette
colours scaled the same way.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..classes import ClassScheme

INPUT_SIZE = 256
NUM_DOWNS = 8  # unet_256: 256 px down to 1x1


class UnetSkipConnectionBlock(nn.Module):
    """One U-Net level: down-convolution, the inner levels (``submodule``), up-convolution, skip concatenation.

    Layout as in the reference: outermost ``[downconv, submodule, uprelu, upconv(, tanh)]``,
    innermost ``[downrelu, downconv, uprelu, upconv, upnorm]``, others
    ``[downrelu, downconv, downnorm, submodule, uprelu, upconv, upnorm(, dropout 0.5)]``.
    ``tanh=False`` (outermost only) leaves the output linear (class logits).
    """

    def __init__(
        self,
        outer_nc: int,
        inner_nc: int,
        input_nc: int | None = None,
        submodule: nn.Module | None = None,
        outermost: bool = False,
        innermost: bool = False,
        use_dropout: bool = False,
        tanh: bool = True,
    ) -> None:
        super().__init__()
        self.outermost = outermost
        input_nc = outer_nc if input_nc is None else input_nc
        downconv = nn.Conv2d(input_nc, inner_nc, kernel_size=4, stride=2, padding=1, bias=False)
        downrelu = nn.LeakyReLU(0.2, True)
        downnorm = nn.BatchNorm2d(inner_nc)
        uprelu = nn.ReLU(True)
        upnorm = nn.BatchNorm2d(outer_nc)
        if outermost:
            upconv = nn.ConvTranspose2d(inner_nc * 2, outer_nc, kernel_size=4, stride=2, padding=1)
            layers = [downconv, submodule, uprelu, upconv] + ([nn.Tanh()] if tanh else [])
        elif innermost:
            upconv = nn.ConvTranspose2d(inner_nc, outer_nc, kernel_size=4, stride=2, padding=1, bias=False)
            layers = [downrelu, downconv, uprelu, upconv, upnorm]
        else:
            upconv = nn.ConvTranspose2d(inner_nc * 2, outer_nc, kernel_size=4, stride=2, padding=1, bias=False)
            layers = [downrelu, downconv, downnorm, submodule, uprelu, upconv, upnorm] + ([nn.Dropout(0.5)] if use_dropout else [])
        self.model = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.outermost:
            return self.model(x)
        return torch.cat([x, self.model(x)], 1)


class UnetGenerator(nn.Module):
    """U-Net generator: (n, input_nc, 256, 256) -> (n, output_nc, 256, 256).

    ngf : filters of the outermost level (64 in the reference); levels have
        ngf, 2 ngf, 4 ngf and then 8 ngf. Dropout 0.5 in the three decoder blocks
        next to the innermost one (``num_downs - 5`` blocks), batch norm throughout.
    tanh : output in [-1, 1] (pix2pix colours); False gives logits (cross-entropy).
    """

    def __init__(
        self, input_nc: int = 3, output_nc: int = 3, num_downs: int = NUM_DOWNS, ngf: int = 64, use_dropout: bool = True, tanh: bool = True
    ) -> None:
        super().__init__()
        if num_downs < 5 or ngf < 1:
            raise ValueError(f"UnetGenerator: need num_downs >= 5 and ngf >= 1, got {num_downs}, {ngf}")
        block = UnetSkipConnectionBlock(ngf * 8, ngf * 8, innermost=True)
        for _ in range(num_downs - 5):
            block = UnetSkipConnectionBlock(ngf * 8, ngf * 8, submodule=block, use_dropout=use_dropout)
        block = UnetSkipConnectionBlock(ngf * 4, ngf * 8, submodule=block)
        block = UnetSkipConnectionBlock(ngf * 2, ngf * 4, submodule=block)
        block = UnetSkipConnectionBlock(ngf, ngf * 2, submodule=block)
        self.model = UnetSkipConnectionBlock(output_nc, ngf, input_nc=input_nc, submodule=block, outermost=True, tanh=tanh)
        self.size = 2**num_downs

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 4 or x.shape[-2:] != (self.size, self.size):
            raise ValueError(f"UnetGenerator: input must be (n, c, {self.size}, {self.size}), got {tuple(x.shape)}")
        return self.model(x)


class NLayerDiscriminator(nn.Module):
    """PatchGAN (reference ``NLayerDiscriminator``, batch norm): (n, input_nc, 256, 256) -> logits (n, 1, 30, 30).

    With n_layers=3 each output sees a 70x70 patch of the input.
    """

    def __init__(self, input_nc: int, ndf: int = 64, n_layers: int = 3) -> None:
        super().__init__()
        layers: list[nn.Module] = [nn.Conv2d(input_nc, ndf, kernel_size=4, stride=2, padding=1), nn.LeakyReLU(0.2, True)]
        mult = 1
        for n in range(1, n_layers):
            previous, mult = mult, min(2**n, 8)
            layers += [
                nn.Conv2d(ndf * previous, ndf * mult, kernel_size=4, stride=2, padding=1, bias=False),
                nn.BatchNorm2d(ndf * mult),
                nn.LeakyReLU(0.2, True),
            ]
        previous, mult = mult, min(2**n_layers, 8)
        layers += [
            nn.Conv2d(ndf * previous, ndf * mult, kernel_size=4, stride=1, padding=1, bias=False),
            nn.BatchNorm2d(ndf * mult),
            nn.LeakyReLU(0.2, True),
            nn.Conv2d(ndf * mult, 1, kernel_size=4, stride=1, padding=1),
        ]
        self.model = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.model(x)


class GANLoss(nn.Module):
    """The reference's GAN loss on discriminator logits: ``vanilla`` (BCE with logits) or ``lsgan`` (MSE)."""

    def __init__(self, mode: str = "vanilla") -> None:
        super().__init__()
        if mode not in ("vanilla", "lsgan"):
            raise ValueError(f"gan_mode must be vanilla or lsgan, got {mode!r}")
        self.loss = nn.BCEWithLogitsLoss() if mode == "vanilla" else nn.MSELoss()

    def forward(self, prediction: torch.Tensor, real: bool) -> torch.Tensor:
        return self.loss(prediction, torch.full_like(prediction, 1.0 if real else 0.0))


def init_weights(net: nn.Module, gain: float = 0.02) -> None:
    """The reference's ``init_type=normal``: conv weights N(0, gain), biases 0, batch-norm weights N(1, gain)."""
    for module in net.modules():
        if isinstance(module, (nn.Conv2d, nn.ConvTranspose2d)):
            nn.init.normal_(module.weight, 0.0, gain)
            if module.bias is not None:
                nn.init.zeros_(module.bias)
        elif isinstance(module, nn.BatchNorm2d):
            nn.init.normal_(module.weight, 1.0, gain)
            nn.init.zeros_(module.bias)


def to_unit_range(images: torch.Tensor) -> torch.Tensor:
    """uint8 images (n, 3, h, w) -> float32 in [-1, 1] (x / 127.5 - 1)."""
    return images.float() / 127.5 - 1.0


def palette_targets(labels: torch.Tensor, scheme: ClassScheme) -> torch.Tensor:
    """Class indices (n, h, w) -> palette colours (n, 3, h, w) float32 in [-1, 1]."""
    palette = to_unit_range(torch.from_numpy(scheme.palette.astype(np.float32)).to(labels.device))
    return palette[labels.long()].permute(0, 3, 1, 2).contiguous()


def nearest_palette(colours: torch.Tensor, scheme: ClassScheme) -> torch.Tensor:
    """Generator colours (n, 3, h, w) in [-1, 1] -> class indices (n, h, w) int64 of the nearest palette colour (Euclidean)."""
    palette = to_unit_range(torch.from_numpy(scheme.palette.astype(np.float32)).to(colours.device))
    distance = ((colours[:, None] - palette[None, :, :, None, None]) ** 2).sum(dim=2)
    return distance.argmin(dim=1)
