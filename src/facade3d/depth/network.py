"""Training, loading and running FCRN-Depth.

Training is seeded and resumable: after every epoch the model, optimiser and
epoch go to ``<checkpoint>.partial``; a run that finds it continues from there
and gives the same weights as an uninterrupted one. The finished checkpoint
(see :mod:`facade3d.checkpoint`) records the architecture, input size, the
training data and a checksum.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import cv2
import numpy as np
import torch

from ..checkpoint import load_checkpoint, pick_device, save_checkpoint
from ..errors import InputError
from ..splits import split
from ..training import BestEpoch, PartialTraining, forward_precision, linear_decay, training_module, weight_average
from .datasets import ConcatDepth, DepthAugment, TorchDepthDataset, load_make3d, load_nyu, load_synthetic
from .fcrn import FCRN, INPUT_SIZE, OUTPUT_SIZE, berhu_loss, normalize_image, normalize_input
from .relief import OFF_WALL_M, ReliefErrors
from .relief_data import ReliefCrops, load_relief_set

log = logging.getLogger(__name__)

KIND = "fcrn-depth"


@dataclass(frozen=True)
class TrainingSettings:
    """Settings of :func:`train_fcrn` (Adam, berHu).

    target : ``relief`` trains on the signed offset from the wall plane in metres (recess
        positive) of façades seen at a fixed metric resolution (:mod:`facade3d.depth.relief`);
        ``relative`` on each image's depth divided by its median (a rectified facade carries
        no cue to its absolute size; the control points give the scale); ``metric`` on depth
        in metres (the paper's Make3D setting).
    threads : torch threads (1 keeps a training steady on a machine that does other work).
    relief_crop : (height, width) of the random crops of relief views (the views are façades
        at 0.04 m/px, often smaller than the paper's 228x304: a smaller crop wastes less of each
        step on padding); inference tiles stay 228x304.
    compile : train through :func:`facade3d.training.training_module` compiled (``benchmarks/throughput.py``).
    view_slopes : (relief) the network also sees how obliquely its camera looks at each pixel
        (:func:`facade3d.synth.relief.view_slopes`), so that a reveal's width tells a depth.
    init_from : a checkpoint of the same architecture whose weights the training starts from
        (:func:`warm_start`; empty: random weights).
    ema_decay : validate and keep an exponential moving average of the weights
        (:func:`facade3d.training.weight_average`) updated after every step with this decay
        (relief: the history also scores the network itself); 0 keeps the network's own weights.
    precision : ``fp32``, or ``bf16`` (:func:`facade3d.training.forward_precision`: the forward pass
        in bfloat16 where the device computes it natively; the loss, the weights and Adam in fp32).
    """

    resnet_depth: int = 18
    target: str = "relative"
    epochs: int = 10
    batch_size: int = 8
    learning_rate: float = 1e-3
    seed: int = 2100
    threads: int = 2
    decay_share: float = 0.0
    relief_crop: tuple[int, int] = INPUT_SIZE
    compile: bool = False
    view_slopes: bool = False
    init_from: str = ""
    ema_decay: float = 0.0
    precision: str = "fp32"

    def learning_rate_at(self, epoch: int) -> float:
        """:func:`facade3d.training.linear_decay` of these settings."""
        return linear_decay(self.learning_rate, self.epochs, self.decay_share, epoch)


def _loader(dataset: TorchDepthDataset, batch_size: int, seed: int, epoch: int, shuffle: bool):
    generator = torch.Generator().manual_seed(seed * 1000 + epoch)
    return torch.utils.data.DataLoader(
        dataset, batch_size=batch_size, shuffle=shuffle, generator=generator, num_workers=0, drop_last=shuffle
    )


def relative(depths: torch.Tensor) -> torch.Tensor:
    """Each depth map (n, 1, h, w) divided by the median of its valid pixels."""
    out = depths.clone()
    for i in range(len(depths)):
        valid = torch.isfinite(depths[i]) & (depths[i] > 0)
        if valid.any():
            out[i] = depths[i] / depths[i][valid].median()
    return out


TARGETS = ("relief", "relative", "metric")


def relief_loss(prediction: torch.Tensor, relief: torch.Tensor) -> torch.Tensor:
    """berHu over the wall's pixels and over those off it (|relief| > 5 cm), each half of the loss.

    Most of a façade is wall (relief 0): under plain berHu, whose small residuals cost |r| and
    whose minimiser is the median, a network learns the flat wall and its decoder's last ReLUs
    die (measured: zero everywhere after one epoch); the balance keeps openings worth half."""
    valid = torch.isfinite(relief)
    off_wall = valid & (relief.abs() > OFF_WALL_M)
    parts = [berhu_loss(prediction, relief, mask) for mask in (valid & ~off_wall, off_wall) if mask.any()]
    return torch.stack(parts).mean() if parts else prediction.sum() * 0.0


def evaluate_relief(model: FCRN, dataset, device: torch.device, batch_size: int = 8) -> dict:
    """Relief RMSE (metres) over every valid pixel and over those off the wall (|relief| > 5 cm),
    beside the zero-relief baseline's (a flat wall) on the same pixels (:class:`.relief.ReliefErrors`)."""
    model.eval()
    errors = ReliefErrors()
    with torch.no_grad():
        for images, relief in _loader(dataset, batch_size, 0, 0, shuffle=False):
            errors.add(model(normalize_input(images.to(device))).cpu().numpy(), relief.numpy())
    scores = errors.scores()
    return {f"relief_rmse_{key}": scores[f"rmse_{key}"] for key in ("all", "off_wall", "all_zero", "off_wall_zero")}


def evaluate_abs_rel(model: FCRN, dataset: TorchDepthDataset, device: torch.device, target: str, batch_size: int = 8) -> float:
    """Mean absolute relative error over the valid pixels of ``dataset`` (targets at the output size),
    against relative or metric targets as the model was trained."""
    model.eval()
    total, count = 0.0, 0
    with torch.no_grad():
        for images, depths in _loader(dataset, batch_size, 0, 0, shuffle=False):
            prediction = model(normalize_image(images.to(device)))
            depths = depths.to(device)
            if target == "relative":
                depths = relative(depths)
            valid = torch.isfinite(depths) & (depths > 0)
            total += float((torch.abs(prediction - depths)[valid] / depths[valid]).sum())
            count += int(valid.sum())
    return total / max(count, 1)


def train_fcrn(
    train: TorchDepthDataset,
    validation: TorchDepthDataset | None,
    checkpoint: str | PathLike[str],
    settings: TrainingSettings,
    training_data: dict,
    device: torch.device | None = None,
) -> dict:
    """Train FCRN with berHu and Adam; write ``checkpoint`` (the best validation epoch's weights);
    return the per-epoch history and the selected epoch.

    ``train`` and ``validation`` give targets at the network's output size for their inputs.
    ``training_data`` (datasets, sizes, split) is recorded in the checkpoint. The validation
    score is the off-wall relief RMSE (relief) or AbsRel, both lower is better.
    """
    if len(train) == 0:
        raise ValueError("the training set is empty")
    if settings.target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {settings.target!r}")
    if settings.view_slopes and settings.target != "relief":
        raise ValueError("view_slopes needs target relief (the view slopes are those of a metric façade view)")
    checkpoint = Path(checkpoint)
    device = device or pick_device()
    precision = forward_precision(settings.precision, device)  # refused before any work where bf16 is emulated
    torch.manual_seed(settings.seed)
    torch.set_num_threads(settings.threads)
    model = FCRN(settings.resnet_depth, signed=settings.target == "relief", view_slopes=settings.view_slopes).to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=settings.learning_rate)
    average = weight_average(model, settings.ema_decay)  # its first update copies the network
    kept = model if average is None else average.module
    modules = {"model": model, "optimizer": optimizer} | ({} if average is None else {"average": average})
    partial = PartialTraining(checkpoint, settings.__dict__, modules)
    resumed = partial.resume(device)
    history, start = (resumed["history"], resumed["epoch"]) if resumed else ([], 0)
    best = BestEpoch(lower=True, saved=resumed.get("best") if resumed else None)
    if resumed is None and settings.init_from:
        warm_start(model, settings.init_from)
    elif resumed is None:
        _initial_bias(model, train, settings.target)
    forward = training_module(model, settings.compile)
    for epoch in range(start, settings.epochs):
        for group in optimizer.param_groups:
            group["lr"] = settings.learning_rate_at(epoch)
        model.train()
        train.set_epoch(epoch)
        began, losses, seen = time.perf_counter(), [], 0
        for step, (images, depths) in enumerate(_loader(train, settings.batch_size, settings.seed, epoch, shuffle=True)):
            images, depths = images.to(device), depths.to(device)
            if settings.target == "relative":
                depths = relative(depths)
            with precision:
                prediction = forward(normalize_input(images)).float()
            loss = relief_loss(prediction, depths) if settings.target == "relief" else berhu_loss(prediction, depths)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if average is not None:
                average.update_parameters(model)
            losses.append(loss.detach().item())
            seen += len(images)
            if step % 10 == 0:
                log.info(
                    "epoch %d/%d step %d: berHu %.4f, %.1f images/s",
                    epoch + 1,
                    settings.epochs,
                    step,
                    losses[-1],
                    seen / (time.perf_counter() - began),
                )
        record = {
            "epoch": epoch + 1,
            "train_berhu": float(np.mean(losses)) if losses else float("nan"),
            "seconds": time.perf_counter() - began,
            "images": seen,
            "learning_rate": settings.learning_rate_at(epoch),
        }
        if validation is not None and len(validation) and settings.target == "relief":
            record.update({f"validation_{k}": v for k, v in evaluate_relief(kept, validation, device).items()})
            if average is not None:  # beside the average's, how the network itself scores
                record["network_validation_relief_rmse_off_wall"] = evaluate_relief(model, validation, device)["relief_rmse_off_wall"]
        elif validation is not None and len(validation):
            record["validation_abs_rel"] = evaluate_abs_rel(kept, validation, device, settings.target)
        history.append(record)
        best.offer(epoch + 1, record.get("validation_relief_rmse_off_wall", record.get("validation_abs_rel")), kept)
        log.info("epoch %d/%d done: %s", epoch + 1, settings.epochs, record)
        partial.save(epoch + 1, history=history, best=best.saved)
    save_checkpoint(
        checkpoint,
        KIND,
        model.config(),
        best.weights,
        {
            "data": training_data,
            "settings": settings.__dict__,
            "history": history,
            "selected_epoch": best.epoch,
            "selected_by": best.selected_by("validation off-wall relief RMSE" if settings.target == "relief" else "validation AbsRel"),
            "device": str(device),
        },
        target=settings.target,
    )
    partial.finish()
    return {"history": history, "selected_epoch": best.epoch}


def training_datasets(
    folder: str | PathLike[str], settings: TrainingSettings, rectified: bool = True, make3d: str = "", nyu: str = ""
) -> tuple[TorchDepthDataset | ReliefCrops, TorchDepthDataset | ReliefCrops, dict]:
    """Training and validation sets of :func:`train_fcrn` and what the checkpoint records of them.

    ``settings.target`` relief: the relief set in ``folder`` (rule relief_training_set), cropped to
    ``settings.relief_crop``. Otherwise the synthetic set in ``folder`` (``rectified``: warped to the
    wall) and the optional Make3D and NYU folders, each split at ``settings.seed``.
    """
    if settings.target == "relief":
        parts = {part: load_relief_set(folder, part) for part in ("train", "val")}  # test views are never used here
        data = {"relief": {part: views.sizes() for part, views in parts.items()}}
        slopes = settings.view_slopes
        train = ReliefCrops(parts["train"], augment=True, seed=settings.seed, size=settings.relief_crop, cache=True, view_slopes=slopes)
        validation = ReliefCrops(parts["val"], augment=False, cache=True, view_slopes=slopes)
    else:
        datasets = [load_synthetic(folder, rectified=rectified)]
        if make3d:
            datasets.append(load_make3d(make3d))
        if nyu:
            datasets.append(load_nyu(nyu))
        splits = {dataset.layout: split(dataset.names, settings.seed) for dataset in datasets}  # test parts are never used here
        data = {layout: {part: len(names) for part, names in parts.items()} for layout, parts in splits.items()}

        def part(name):
            return ConcatDepth([d.subset(splits[d.layout][name]) for d in datasets])

        train = TorchDepthDataset(part("train"), DepthAugment(INPUT_SIZE), seed=settings.seed, size=INPUT_SIZE, target_size=OUTPUT_SIZE)
        validation = TorchDepthDataset(part("val"), None, size=INPUT_SIZE, target_size=OUTPUT_SIZE)
    log.info("training data: %s", data)
    return train, validation, {"datasets": data, "split_seed": settings.seed}


def warm_start(model: FCRN, path: str | PathLike[str]) -> None:
    """Start ``model`` from the weights of the checkpoint at ``path`` (same ResNet depth and target): an
    image-only model's first convolution grows zero weights for the view slopes, so that the network
    starts as the image-only one and learns what the slopes add."""
    payload = load_checkpoint(path, KIND, {"resnet_depth": model.resnet_depth, "signed": model.signed})
    state = {name: tensor.float() if tensor.is_floating_point() else tensor for name, tensor in payload["state_dict"].items()}
    first = "encoder.conv1.weight"
    own = model.state_dict()[first]
    if state[first].shape[1] < own.shape[1]:
        grown = torch.zeros_like(own)
        grown[:, : state[first].shape[1]] = state[first]
        state[first] = grown
    elif state[first].shape != own.shape:
        raise InputError(path, f"its first convolution is {tuple(state[first].shape)}, the model's {tuple(own.shape)}")
    model.load_state_dict(state)
    log.info("training starts from the weights of %s (sha256 %s)", path, payload["sha256"][:12])


def _initial_bias(model: FCRN, train: TorchDepthDataset, target: str) -> None:
    """Start the output at the training targets' median (the final ReLU otherwise starts half dead);
    relief starts at the wall (0)."""
    start = 0.0 if target == "relief" else 1.0
    if target == "metric":
        depths = np.concatenate([train[i][1].numpy().ravel() for i in range(min(len(train), 32))])
        depths = depths[np.isfinite(depths) & (depths > 0)]
        start = float(np.median(depths)) if depths.size else start
    with torch.no_grad():
        model.predict.bias.fill_(start)


def load_fcrn(
    path: str | PathLike[str], resnet_depth: int | None = None, device: torch.device | None = None, relief: bool | None = None
) -> tuple[FCRN, dict]:
    """The model of a checkpoint (checked: file, kind, checksum, ``resnet_depth`` when given, and with
    ``relief`` True / False that it predicts relief / depth)."""
    payload = load_checkpoint(path, KIND, None if resnet_depth is None else {"resnet_depth": resnet_depth})
    target = payload.get("target", "relative")
    if relief is not None and relief != (target == "relief"):
        raise InputError(
            path,
            f"a {target} model, where "
            + (
                "a relief model (metres from the wall plane, target: relief) is needed"
                if relief
                else "a depth model (target relative or metric) is needed"
            )
            + ": give the other checkpoint, or train one with depth.train.target set accordingly",
        )
    architecture = payload["architecture"]
    model = FCRN(
        architecture["resnet_depth"],
        architecture["fast_upprojection"],
        architecture["dropout"],
        architecture.get("signed", False),
        architecture.get("view_slopes", False),
    )
    model.load_state_dict(payload["state_dict"])
    model.to(device or pick_device()).eval()
    return model, payload


def predict_depth(model: FCRN, image: np.ndarray, size: tuple[int, int] | None = None) -> np.ndarray:
    """Depth (h, w) float32 metres of an RGB image (H, W, 3) uint8.

    The image is resized to the network input (304x228), the 160x128 output is
    up-sampled bilinearly to ``size`` = (height, width) (default: the image's).
    """
    if model.signed:
        raise ValueError("this model predicts relief, not depth: use facade3d.depth.relief.predict_relief")
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"image must be (h, w, 3) uint8, got {image.dtype} {image.shape}")
    size = tuple(size or image.shape[:2])
    resized = cv2.resize(image, INPUT_SIZE[::-1], interpolation=cv2.INTER_AREA)
    device = next(model.parameters()).device
    tensor = torch.from_numpy(resized).permute(2, 0, 1)[None].to(device)
    model.eval()
    with torch.no_grad():
        output = model(normalize_image(tensor))
        depth = torch.nn.functional.interpolate(output, size=size, mode="bilinear", align_corners=False)
    return depth[0, 0].cpu().numpy().astype(np.float32)


NETWORK_SIZES = {"input": list(INPUT_SIZE), "output": list(OUTPUT_SIZE)}
