"""Training, loading and running the facade segmentation networks.

Two models on the same U-Net-256 (:mod:`.pix2pix`), chosen by ``model``:

- ``pix2pix``: the generator paints the class palette colours (targets: palette
  colours in [-1, 1]), trained with a conditional PatchGAN loss (``gan_mode``
  vanilla or lsgan, as the reference's ``--gan_mode``) plus ``lambda_l1`` * L1
  (Isola et al. 2017; the paper's set-up). Colours map back to classes by the
  nearest palette colour.
- ``unet_ce``: the same U-Net with one output channel per class (no Tanh), trained
  with cross-entropy; classes by argmax. Optionally class-balanced (median-frequency
  weights), and an ambiguous label (a set of classes, :func:`facade3d.classes.target_codes`)
  costs -log of the probability of its whole set.

The façade reaches the network either stretched to 256x256 (``short_side`` None, the
paper's) or at its native aspect: scaled to ``short_side`` and covered by half-overlapping
256x256 tiles whose class probabilities are blended with tent weights (:mod:`facade3d.tiles`);
either way each input's probabilities are averaged with its mirror image's (:func:`predict`).
The checkpoint records which, so a model is run the way it was trained.

Training is seeded and resumable: after every epoch the networks, optimisers,
history and the best epoch so far go to ``<checkpoint>.partial``; a run that finds
it continues and ends with the same weights as an uninterrupted one; a partial made
with other settings is refused. The validation set picks the epoch whose weights
are kept (highest mean IoU); the test set is never seen here. The checkpoint
(:mod:`facade3d.checkpoint`, kind ``facade-segmentation``) holds the generator only.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from os import PathLike
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from ..checkpoint import load_checkpoint, pick_device, save_checkpoint
from ..classes import SCHEMES, ClassScheme
from ..errors import InputError
from ..tiles import tent_weights, tile_starts
from ..training import PRECISIONS, BestEpoch, PartialTraining, forward_precision, linear_decay, training_module, weight_average
from .datasets import load_split, training_records
from .pix2pix import (
    INPUT_SIZE,
    NUM_DOWNS,
    GANLoss,
    NLayerDiscriminator,
    UnetGenerator,
    init_weights,
    nearest_palette,
    palette_targets,
    to_unit_range,
)
from .train_data import CropAugment, SegmentationTensors, SquareAugment, resize_labels, resize_short_side

log = logging.getLogger(__name__)

KIND = "facade-segmentation"
MODELS = ("pix2pix", "unet_ce")
CLASS_WEIGHTING = ("none", "median_frequency")


@dataclass(frozen=True)
class SegmentationSettings:
    """Settings of :func:`train_segmentation`; defaults are the paper's / the reference's pix2pix.

    model : ``pix2pix`` or ``unet_ce``. ngf, ndf : generator / discriminator width
        (64 in the reference). gan_mode : ``vanilla`` (BCE) or ``lsgan``. lambda_l1 : weight of
        the L1 term (100). Adam with ``learning_rate`` and betas (``beta1``, 0.999), both networks.
        scheme : class scheme of the outputs (``etrims`` for the workflow).
        class_weighting : ``none`` or ``median_frequency`` (unet_ce). short_side : None (square
        input) or the shorter side (pixels) of the native-aspect façade the 256x256 crops and tiles cut.
        crop_scale : (low, high) of the native-aspect crops' scale (:class:`~.train_data.CropAugment`'s
            ``scale_range``, drawn log-uniformly), so the network sees openings larger and smaller than at ``short_side``.
        repeat : times each epoch sees a dataset's training images (``{layout: n}``; 1 when not named),
        to give a small dataset of the photos users bring its weight beside larger ones.
        partial_labels : ``{layout: {class: [classes]}}``, a dataset's labels of ``class`` read in
            its training part as "any of ``classes``" (:func:`~.datasets.training_records`), for
            labels known to leave things out; validation and test keep the labels as drawn.
        compile : train the generator through :func:`facade3d.training.training_module` compiled
        (``benchmarks/throughput.py``).
        ema_decay : validate and keep an exponential moving average of the generator's weights
            (:func:`facade3d.training.weight_average`) updated after every step with this decay
            (0: the generator itself); the history then also scores the generator itself every
            tenth epoch and at the last (validation costs about half a training epoch).
        precision : ``fp32``, or ``bf16`` (unet_ce; :func:`facade3d.training.forward_precision`: the
            forward pass in bfloat16 where the device computes it natively, the loss and Adam in fp32).
    """

    model: str = "pix2pix"
    ngf: int = 64
    ndf: int = 64
    gan_mode: str = "vanilla"
    lambda_l1: float = 100.0
    epochs: int = 200
    batch_size: int = 4
    learning_rate: float = 2e-4
    beta1: float = 0.5
    scheme: str = "etrims"
    seed: int = 2100
    threads: int = 2
    class_weighting: str = "none"
    short_side: int | None = None
    crop_scale: tuple[float, float] = (0.75, 1.33)
    decay_share: float = 0.0
    repeat: dict[str, int] = field(default_factory=dict)
    partial_labels: dict[str, dict[str, list[str]]] = field(default_factory=dict)
    compile: bool = False
    ema_decay: float = 0.0
    precision: str = "fp32"

    def learning_rate_at(self, epoch: int) -> float:
        """:func:`facade3d.training.linear_decay` of these settings."""
        return linear_decay(self.learning_rate, self.epochs, self.decay_share, epoch)

    def __post_init__(self) -> None:
        if not 0 <= self.decay_share <= 1:
            raise ValueError(f"decay_share must be in [0, 1], got {self.decay_share}")
        if self.class_weighting not in CLASS_WEIGHTING:
            raise ValueError(f"class_weighting must be one of {', '.join(CLASS_WEIGHTING)}, got {self.class_weighting!r}")
        if self.precision not in PRECISIONS or (self.precision == "bf16" and self.model != "unet_ce"):
            raise ValueError(f"precision must be fp32, or bf16 with model unet_ce; got {self.precision!r} with {self.model}")
        if not 0 <= self.ema_decay < 1:
            raise ValueError(f"ema_decay must be in [0, 1), got {self.ema_decay}")
        object.__setattr__(self, "crop_scale", tuple(float(v) for v in self.crop_scale))
        if len(self.crop_scale) != 2 or not 0 < self.crop_scale[0] <= self.crop_scale[1]:
            raise ValueError(f"crop_scale must be (low, high) with 0 < low <= high, got {self.crop_scale}")
        if self.short_side is not None and self.short_side < INPUT_SIZE:
            raise ValueError(f"short_side must be >= {INPUT_SIZE} (the tile) or None, got {self.short_side}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        if self.gan_mode not in ("vanilla", "lsgan"):
            raise ValueError(f"gan_mode must be vanilla or lsgan, got {self.gan_mode!r}")
        if any(not isinstance(times, int) or times < 1 for times in self.repeat.values()):
            raise ValueError(f"repeat must give each dataset a whole number of times >= 1, got {self.repeat}")
        if any(
            not isinstance(classes, dict) or not all(isinstance(m, (list, tuple)) and m for m in classes.values())
            for classes in self.partial_labels.values()
        ):
            raise ValueError(f"partial_labels must map each dataset to {{class: [classes]}}, got {self.partial_labels}")
        if min(self.ngf, self.ndf, self.epochs, self.batch_size, self.threads) < 1 or self.learning_rate <= 0:
            raise ValueError(f"ngf, ndf, epochs, batch_size, threads must be >= 1 and learning_rate > 0: {self}")


class Segmenter(nn.Module):
    """A U-Net-256 generator and how its output becomes classes.

    forward : images (n, 3, 256, 256) in [-1, 1] -> colours (n, 3, ...) in [-1, 1] (pix2pix)
        or class logits (n, classes, ...) (unet_ce).
    class_weights : the cross-entropy's class weights when it was class-balanced (unet_ce). A weighted
        loss moves the network's posterior by the weights; :meth:`classes` divides them out again
        (the prior correction of logit adjustment), so the decision is that of the data, while the
        weights still gave rare classes their gradient.
    """

    def __init__(self, model: str, scheme: ClassScheme, ngf: int, short_side: int | None = None, class_weights=None) -> None:
        super().__init__()
        if model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
        self.kind, self.scheme, self.ngf = model, scheme, int(ngf)
        self.short_side = None if short_side is None else int(short_side)
        self.class_weights = None if class_weights is None else [float(w) for w in class_weights][: len(scheme.names)]
        outputs = 3 if model == "pix2pix" else len(scheme.names)
        self.generator = UnetGenerator(3, outputs, NUM_DOWNS, ngf, use_dropout=True, tanh=model == "pix2pix")

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.generator(images)

    def classes(self, output: torch.Tensor) -> torch.Tensor:
        """Network output (logits or log-probabilities) -> class indices (n, h, w) int64: the nearest
        palette colour (pix2pix), or the argmax with the training's class weights divided out (unet_ce)."""
        if self.kind == "pix2pix":
            return nearest_palette(output, self.scheme)
        if self.class_weights is not None:
            output = output - torch.tensor(self.class_weights, device=output.device).log()[None, :, None, None]
        return output.argmax(dim=1)

    def colours(self, output: torch.Tensor) -> torch.Tensor:
        """Network output -> the colour image (n, 3, h, w) in [0, 1]: the generator's own colours (pix2pix)
        or the palette colour of the predicted class (unet_ce)."""
        if self.kind == "pix2pix":
            return (output.clamp(-1, 1) + 1) / 2
        return (palette_targets(self.classes(output), self.scheme) + 1) / 2

    def scores(self, output: torch.Tensor) -> torch.Tensor:
        """What tiles average: class probabilities (unet_ce) or colours in [-1, 1] (pix2pix)."""
        return output if self.kind == "pix2pix" else output.softmax(dim=1)

    def config(self) -> dict:
        inference = (
            {"mode": "square"}
            if self.short_side is None
            else {"mode": "tiles", "short_side": self.short_side, "tile": INPUT_SIZE, "stride": INPUT_SIZE // 2}
        )
        if self.class_weights is not None:
            inference["class_weights"] = self.class_weights
        return {
            "model": self.kind,
            "ngf": self.ngf,
            "generator": "unet_256",
            "num_downs": NUM_DOWNS,
            "norm": "batch",
            "input_size": INPUT_SIZE,
            "scheme": self.scheme.name,
            "classes": list(self.scheme.names),
            "inference": inference,
        }


def _loader(dataset: SegmentationTensors, batch_size: int, seed: int, epoch: int, shuffle: bool):
    generator = torch.Generator().manual_seed(seed * 1000 + epoch)
    return torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, generator=generator, num_workers=0)


def validation_scores(model: Segmenter, dataset: SegmentationTensors, device: torch.device) -> dict:
    """Pixel accuracy and mean IoU (classes present in the truth) on ``dataset``'s resized samples,
    predicted as :func:`predict` does; ambiguous pixels (set codes) are left out."""
    from .metrics import confusion_matrix, scores

    classes = len(model.scheme.names)
    confusion = np.zeros((classes, classes), dtype=np.int64)
    for index in range(len(dataset)):
        image, codes = dataset.sample(index)
        predicted = upsample_labels(predict(model, image, mirror=False)[0], codes.shape)
        known = codes < classes
        confusion += confusion_matrix(codes[known], predicted[known], classes)
    result = scores(confusion, model.scheme)
    return {"pixel_accuracy": result["pixel_accuracy"], "mean_iou": result["mean_iou"]}


def partial_label_loss(logits: torch.Tensor, codes: torch.Tensor, sets: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """Cross-entropy where a pixel's target may be a set of classes: -log sum of their probabilities.

    logits (n, c, h, w); codes (n, h, w) int64 rows of ``sets`` (codes, c) bool; ``weights`` (codes,)
    per code (None: 1). Singleton codes give exactly the (weighted) cross-entropy; the weighted mean
    is over pixels, as torch's ``cross_entropy(weight=...)``.
    """
    log_p = logits.log_softmax(dim=1)
    allowed = sets[codes].permute(0, 3, 1, 2)
    per_pixel = -log_p.masked_fill(~allowed, float("-inf")).logsumexp(dim=1)
    if weights is None:
        return per_pixel.mean()
    w = weights[codes]
    return (per_pixel * w).sum() / w.sum()


def train_segmentation(
    train: SegmentationTensors,
    validation: SegmentationTensors | None,
    checkpoint: str | PathLike[str],
    settings: SegmentationSettings,
    training_data: dict,
    device: torch.device | None = None,
) -> dict:
    """Train ``settings.model``; write ``checkpoint`` (the best validation epoch's generator); return the history.

    ``train`` / ``validation`` : tensors in ``settings.scheme`` (their scheme must match);
    ``training_data`` (datasets, split, augmentation) is recorded in the checkpoint.
    Returns ``{"history": [per-epoch dict], "selected_epoch": int}``.
    """
    if len(train) == 0:
        raise ValueError("the training set is empty")
    scheme = SCHEMES[settings.scheme]
    for name, part in (("train", train), ("validation", validation)):
        if part is not None and part.scheme.names != scheme.names:
            raise ValueError(f"{name} set is in scheme {part.scheme.name}, the settings say {settings.scheme}")
    checkpoint = Path(checkpoint)
    device = device or pick_device()
    precision = forward_precision(settings.precision, device)  # refused before any work where bf16 is emulated
    torch.manual_seed(settings.seed)
    torch.set_num_threads(settings.threads)
    model = Segmenter(settings.model, scheme, settings.ngf, settings.short_side).to(device)
    init_weights(model)
    if settings.short_side != train.short_side or (settings.short_side and not isinstance(train.augment, CropAugment)):
        raise ValueError(
            f"settings.short_side is {settings.short_side}, the training samples' {train.short_side} "
            f"(native-aspect samples need a CropAugment, got {type(train.augment).__name__})"
        )
    sets = torch.from_numpy(train.sets).to(device)
    first_member = torch.from_numpy(train.sets.argmax(axis=1)).to(device)  # pix2pix paints one colour: a set's first class
    weights = torch.from_numpy(train.class_weights()).to(device) if settings.class_weighting == "median_frequency" else None
    if weights is not None:
        log.info("class weights (median frequency): %s", dict(zip(scheme.names, weights.tolist())))
        model.class_weights = weights.tolist()[: len(scheme.names)]  # divided out at the decision, validation included
    betas = (settings.beta1, 0.999)
    optimizer = torch.optim.Adam(model.parameters(), lr=settings.learning_rate, betas=betas)
    gan = settings.model == "pix2pix"
    if gan:
        discriminator = NLayerDiscriminator(6, settings.ndf, n_layers=3).to(device)
        init_weights(discriminator)
        optimizer_d = torch.optim.Adam(discriminator.parameters(), lr=settings.learning_rate, betas=betas)
        gan_loss = GANLoss(settings.gan_mode).to(device)
    average = weight_average(model, settings.ema_decay)  # a copy of the model, class weights included
    kept = model if average is None else average.module
    modules = {"model": model, "optimizer": optimizer}
    if gan:
        modules.update(discriminator=discriminator, optimizer_d=optimizer_d)
    if average is not None:
        modules.update(average=average)
    partial = PartialTraining(checkpoint, asdict(settings), modules)
    resumed = partial.resume(device)
    history, start = (resumed["history"], resumed["epoch"]) if resumed else ([], 0)
    best = BestEpoch(lower=False, saved=resumed["best"] if resumed else None)
    forward = training_module(model, settings.compile)
    for epoch in range(start, settings.epochs):
        for group in optimizer.param_groups + (optimizer_d.param_groups if gan else []):
            group["lr"] = settings.learning_rate_at(epoch)
        model.train()
        train.set_epoch(epoch)
        began, sums, steps, seen = time.perf_counter(), {}, 0, 0
        for images, labels in _loader(train, settings.batch_size, settings.seed, epoch, shuffle=True):
            images, labels = to_unit_range(images.to(device)), labels.to(device)
            if gan:
                losses = pix2pix_step(
                    forward,
                    discriminator,
                    optimizer,
                    optimizer_d,
                    gan_loss,
                    images,
                    palette_targets(first_member[labels], scheme),
                    settings.lambda_l1,
                )
            else:
                with precision:
                    logits = forward(images).float()
                loss = partial_label_loss(logits, labels, sets, weights)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                losses = {"cross_entropy": loss.item()}
            if average is not None:
                average.update_parameters(model)
            for key, value in losses.items():
                sums[key] = sums.get(key, 0.0) + value
            steps, seen = steps + 1, seen + len(images)
            if steps % 10 == 1:
                log.info(
                    "epoch %d/%d step %d: %s, %.2f images/s",
                    epoch + 1,
                    settings.epochs,
                    steps,
                    ", ".join(f"{k} {v:.4f}" for k, v in losses.items()),
                    seen / (time.perf_counter() - began),
                )
        record = {
            "epoch": epoch + 1,
            **{f"train_{k}": v / steps for k, v in sums.items()},
            "seconds": time.perf_counter() - began,
            "images": seen,
            "learning_rate": settings.learning_rate_at(epoch),
        }
        if validation is not None and len(validation):
            record.update({f"validation_{k}": v for k, v in validation_scores(kept, validation, device).items()})
            if average is not None and ((epoch + 1) % 10 == 0 or epoch + 1 == settings.epochs):
                record["network_validation_mean_iou"] = validation_scores(model, validation, device)["mean_iou"]
        history.append(record)
        best.offer(epoch + 1, record.get("validation_mean_iou"), kept)
        log.info("epoch %d/%d done: %s", epoch + 1, settings.epochs, record)
        partial.save(epoch + 1, history=history, best=best.saved)
    save_checkpoint(
        checkpoint,
        KIND,
        kept.config(),
        best.weights,
        {
            "data": training_data,
            "settings": asdict(settings),
            "history": history,
            "selected_epoch": best.epoch,
            "selected_by": best.selected_by("validation mean IoU"),
            "device": str(device),
        },
    )
    partial.finish()
    return {"history": history, "selected_epoch": best.epoch}


def training_tensors(
    data: Mapping[str, str | PathLike[str]], settings: SegmentationSettings
) -> tuple[SegmentationTensors, SegmentationTensors | None, dict]:
    """Training and validation tensors (None when no dataset has a validation part) of the datasets
    ``{layout: folder}``, split at ``settings.seed``, each training part ``settings.repeat`` times,
    and what the checkpoint records of them (:func:`train_segmentation`'s ``training_data``)."""
    splits = {layout: load_split(layout, root, settings.seed) for layout, root in data.items()}  # test parts are never used here
    sizes = {layout: {part: len(records) for part, records in parts.items()} for layout, parts in splits.items()}
    log.info("training data: %s", sizes)
    scheme = SCHEMES[settings.scheme]
    augment = SquareAugment() if settings.short_side is None else CropAugment(scale_range=settings.crop_scale)
    train = SegmentationTensors(
        training_records(splits, settings.repeat, settings.partial_labels),
        scheme,
        augment,
        seed=settings.seed,
        short_side=settings.short_side,
    )
    validation = SegmentationTensors([r for parts in splits.values() for r in parts["val"]], scheme, short_side=settings.short_side)
    record = {
        "datasets": sizes,
        "repeat": settings.repeat,
        "partial_labels": settings.partial_labels,
        "split_seed": settings.seed,
        "augment": repr(augment),
    }
    return train, validation if len(validation) else None, record


def pix2pix_step(model, discriminator, optimizer, optimizer_d, gan_loss, images, targets, lambda_l1) -> dict:
    """One reference pix2pix iteration: D on (input, fake) and (input, real), then G (GAN + lambda * L1)."""
    fake = model(images)
    for p in discriminator.parameters():
        p.requires_grad_(True)
    optimizer_d.zero_grad()
    loss_d = 0.5 * (
        gan_loss(discriminator(torch.cat([images, fake.detach()], 1)), False)
        + gan_loss(discriminator(torch.cat([images, targets], 1)), True)
    )
    loss_d.backward()
    optimizer_d.step()
    for p in discriminator.parameters():
        p.requires_grad_(False)
    optimizer.zero_grad()
    loss_g_gan = gan_loss(discriminator(torch.cat([images, fake], 1)), True)
    loss_l1 = nn.functional.l1_loss(fake, targets)
    (loss_g_gan + lambda_l1 * loss_l1).backward()
    optimizer.step()
    return {"d": loss_d.item(), "g_gan": loss_g_gan.item(), "l1": loss_l1.item()}


def load_segmenter(
    path: str | PathLike[str],
    architecture: dict | None = None,
    device: torch.device | None = None,
    reference: bool = False,
    scheme: str = "etrims",
) -> tuple[Segmenter, dict]:
    """The model of a checkpoint, in eval mode with its weights channels-last (the convolutions'
    faster layout on CPU: ×1.4 for v2 on one core, the same labels), and the checkpoint's metadata.

    A facade3d checkpoint is checked (file, kind, checksum, and the ``architecture`` keys given,
    e.g. ``{"model": "pix2pix", "scheme": "etrims"}``). ``reference=True`` also accepts the
    reference implementation's ``latest_net_G.pth`` (a raw unet_256 / batch-norm state dict of a
    3-channel colour generator; width read from the weights) painting ``scheme``'s palette.
    """
    path = Path(path)
    if reference and path.is_file():
        raw = _raw_state_dict(path)
        if raw is not None:
            return _from_reference(path, raw, SCHEMES[scheme], architecture, device)
    payload = load_checkpoint(path, KIND, architecture)
    config = payload["architecture"]
    if config.get("scheme") not in SCHEMES:
        raise InputError(path, f"unknown class scheme {config.get('scheme')!r}")
    inference = config.get("inference", {"mode": "square"})
    model = Segmenter(
        config["model"],
        SCHEMES[config["scheme"]],
        config["ngf"],
        inference.get("short_side") if inference["mode"] == "tiles" else None,
        inference.get("class_weights"),
    )
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise InputError(path, f"weights do not fit the recorded architecture {config} ({exc})") from None
    model.to(device or pick_device(), memory_format=torch.channels_last).eval()
    return model, payload


def _raw_state_dict(path: Path) -> dict | None:
    """The file's content when it is a plain state dict (name -> tensor), else None."""
    try:
        content = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for a damaged or foreign file
        raise InputError(path, f"not a readable weights file ({type(exc).__name__}: {exc})") from None
    if isinstance(content, dict) and content and all(isinstance(v, torch.Tensor) for v in content.values()):
        return dict(content)
    return None


def _from_reference(path: Path, state: dict, scheme: ClassScheme, architecture: dict | None, device) -> tuple[Segmenter, dict]:
    first = state.get("model.model.0.weight")
    if first is None or first.ndim != 4 or first.shape[1] != 3:
        raise InputError(path, "not a unet_256 generator state dict of the reference implementation (no 3-channel model.model.0.weight)")
    model = Segmenter("pix2pix", scheme, int(first.shape[0]))
    if architecture:
        for key, value in architecture.items():
            if model.config().get(key) != value:
                raise InputError(
                    path, f"architecture mismatch: {key} is {model.config().get(key)!r} in the file, {value!r} in the configuration"
                )
    expected = model.generator.state_dict()
    missing = [k for k in expected if k not in state and not k.endswith("num_batches_tracked")]  # absent from pre-0.4 files
    unexpected = [k for k in state if k not in expected]
    wrong = [k for k in expected if k in state and state[k].shape != expected[k].shape]
    if missing or unexpected or wrong:
        raise InputError(
            path,
            f"not a reference unet_256 (norm=batch) generator of width {first.shape[0]}: "
            f"missing {missing[:3]}, unexpected {unexpected[:3]}, wrong shape {wrong[:3]}",
        )
    model.generator.load_state_dict({**expected, **state})
    model.to(device or pick_device(), memory_format=torch.channels_last).eval()
    from ..checkpoint import weights_sha256

    return model, {
        "kind": KIND,
        "architecture": model.config(),
        "sha256": weights_sha256(state),
        "training": {"data": "reference implementation"},
    }


def _as_tensor(image: np.ndarray, device: torch.device) -> torch.Tensor:
    return to_unit_range(torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1)))[None].to(device))


def _mirrored_scores(model: Segmenter, images: torch.Tensor, mirror: bool) -> torch.Tensor:
    """What tiles average (:meth:`Segmenter.scores`) of images (n, 3, h, w); with ``mirror``, the mean of
    the images' and their left-right mirror images' scores (a façade mirrored is still a façade)."""
    if not mirror:
        return model.scores(model(images))
    scores = model.scores(model(torch.cat([images, images.flip(-1)])))
    return (scores[: len(images)] + scores[len(images) :].flip(-1)) / 2


def _tiled_scores(model: Segmenter, image: np.ndarray, device: torch.device, mirror: bool) -> torch.Tensor:
    """The network's scores (1, k, h, w) over half-overlapping tiles of the native-aspect image,
    blended with :func:`facade3d.tiles.tent_weights`."""
    image, _ = resize_short_side(image, np.zeros(image.shape[:2], np.uint8), model.short_side)
    height, width = image.shape[:2]
    padded = cv2.copyMakeBorder(image, 0, max(0, INPUT_SIZE - height), 0, max(0, INPUT_SIZE - width), cv2.BORDER_REFLECT_101)
    corners = [(y, x) for y in tile_starts(padded.shape[0], INPUT_SIZE) for x in tile_starts(padded.shape[1], INPUT_SIZE)]
    tiles = torch.cat([_as_tensor(padded[y : y + INPUT_SIZE, x : x + INPUT_SIZE], device) for y, x in corners])
    scores = _mirrored_scores(model, tiles, mirror)
    weights = torch.from_numpy(tent_weights(INPUT_SIZE, INPUT_SIZE)).to(device)
    total = torch.zeros((1, scores.shape[1], *padded.shape[:2]), device=device)
    weight = torch.zeros((1, 1, *padded.shape[:2]), device=device)
    for tile, (y, x) in zip(scores, corners):
        total[..., y : y + INPUT_SIZE, x : x + INPUT_SIZE] += tile * weights
        weight[..., y : y + INPUT_SIZE, x : x + INPUT_SIZE] += weights
    return (total / weight)[..., :height, :width]


def predict(model: Segmenter, image: np.ndarray, mirror: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Labels (h, w) uint8 in the model's scheme and the colour image (h, w, 3) float32 in [0, 1]
    of an RGB image (H, W, 3) uint8, as the model was trained: stretched to 256x256 (h = w = 256),
    or at its native aspect scaled to the model's ``short_side`` (min(h, w) = short_side).
    ``mirror``: average the scores of the image and of its mirror image (twice the network's
    time; on the validation parts a little better for every dataset, docs/models.md)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"image must be (h, w, 3) uint8, got {image.dtype} {image.shape}")
    device = next(model.parameters()).device
    model.eval()
    with torch.no_grad():
        if model.short_side is None:
            shrink = image.shape[0] * image.shape[1] > INPUT_SIZE * INPUT_SIZE
            resized = cv2.resize(image, (INPUT_SIZE, INPUT_SIZE), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
            scores = _mirrored_scores(model, _as_tensor(resized, device), mirror)
        else:
            scores = _tiled_scores(model, image, device, mirror)
        output = scores if model.kind == "pix2pix" else scores.clamp_min(1e-12).log()
        labels = model.classes(output)[0].to(torch.uint8).cpu().numpy()
        colours = model.colours(output)[0].permute(1, 2, 0).cpu().numpy().astype(np.float32)
    return labels, colours


def predict_labels(model: Segmenter, image: np.ndarray, mirror: bool = True) -> np.ndarray:
    """Class indices (h, w) uint8 in the model's scheme (eTRIMS for the workflow) of an RGB image, as :func:`predict`."""
    return predict(model, image, mirror)[0]


def upsample_labels(labels: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Labels (h, w) -> (height, width) = ``size`` by nearest neighbour (no new classes)."""
    return resize_labels(labels, tuple(size))
