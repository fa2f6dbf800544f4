"""Training and inference throughput of the two networks on this machine's CPU, beside its GEMM rate.

    .venv/bin/python benchmarks/throughput.py networks [--rounds 7] [--variants eager compile ...]
        [--relief-set results/training/relief]
    .venv/bin/python benchmarks/throughput.py training --relief-set DIR --segmentation-data LAYOUT=DIR ...
        [--epochs 4] [--variants eager compile bf16 compile+bf16]

``networks``:
For FCRN-18 (relief, the shipped training's 128x160 crops, batch 8) and the U-Net (unet_ce,
ngf 16, 256x256 crops, batch 8) it times a training step (forward, loss, backward, Adam) and a
forward pass without gradients in each variant of how the same network runs:

- ``eager``: as the trainings ran before ``compile`` was a setting;
- ``channels_last``: the network and its input in NHWC memory order;
- ``compile``: ``torch.compile`` (Inductor, C++ kernels; the first steps compile);
- ``compile+channels_last``;
- ``bf16``, ``compile+bf16``: ``torch.autocast`` to bfloat16, as ``precision: bf16`` trains (a CPU
  without native bf16 emulates it: there one step per round, in the first two rounds only).

The variants' steps alternate round by round on one machine, so a burst of other load falls on
all of them; the table gives medians over the rounds, images per second, the network's floating
point operations per image (``torch.utils.flop_counter``: convolutions and matrix products) and
the share of the machine's fp32 GEMM rate (2048x2048 matrices, the same threads) they reach.
``--relief-set`` also times what the depth training's data loader does per image: decoding each
view every epoch against decoding it once (``ReliefCrops(cache=True)``).

``training``: each network trained by the workflow's own training functions once per variant
(``--variants``: eager, compile, bf16, compile+bf16), from the same seed on the same data (a relief set; segmentation datasets by layout),
one after the other: images per second (median over the epochs after the first, which compiles)
and the validation score of each epoch (off-wall relief RMSE, lower is better; mean IoU, higher
is better), so that a faster variant is kept only at the same accuracy.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import pandas as pd
import torch
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from facade3d.classes import ETRIMS  # noqa: E402
from facade3d.depth.fcrn import FCRN, normalize_image, output_size  # noqa: E402
from facade3d.depth.network import relief_loss  # noqa: E402
from facade3d.segment.network import Segmenter  # noqa: E402
from facade3d.training import native_bf16, training_module  # noqa: E402

VARIANTS = ("eager", "channels_last", "compile", "compile+channels_last", "bf16", "compile+bf16")
TRAINING_VARIANTS = ("eager", "compile", "bf16", "compile+bf16")
BATCH = 8
#: Rounds of the bf16 variants on a CPU without native bf16, which emulates them some 20x slower.
SLOW_ROUNDS = 2
EMULATED_BF16 = not native_bf16(torch.device("cpu"))


def gemm_rate(threads: int, size: int = 2048, repeat: int = 7) -> float:
    """fp32 matrix product rate in GFLOP/s (median of ``repeat``)."""
    torch.set_num_threads(threads)
    a, b = torch.rand(size, size), torch.rand(size, size)
    a @ b
    times = []
    for _ in range(repeat):
        began = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - began)
    return 2 * size**3 / statistics.median(times) / 1e9


def network(name: str):
    """(model, images, loss of the output) of a training step at the shipped trainings' sizes."""
    torch.manual_seed(0)
    if name == "FCRN-18 relief":
        images = torch.rand(BATCH, 3, 128, 160)
        target = torch.rand(BATCH, 1, *output_size((128, 160)))
        return FCRN(18, signed=True), normalize_image(images), lambda out: relief_loss(out.float(), target)
    labels = torch.randint(0, len(ETRIMS.names), (BATCH, 256, 256))
    return Segmenter("unet_ce", ETRIMS, 16), torch.rand(BATCH, 3, 256, 256) * 2 - 1, lambda out: F.cross_entropy(out.float(), labels)


def flops_per_image(name: str) -> tuple[float, float]:
    """(training step, forward) floating point operations per image."""
    model, images, loss = network(name)
    with FlopCounterMode(display=False) as counter:
        loss(model(images)).backward()
    train = counter.get_total_flops()
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        model.eval()(images)
    return train / BATCH, counter.get_total_flops() / BATCH


class Runner:
    """One variant's training step and forward pass, built once."""

    def __init__(self, name: str, variant: str) -> None:
        model, images, self.loss = network(name)
        if "channels_last" in variant:
            model, images = model.to(memory_format=torch.channels_last), images.contiguous(memory_format=torch.channels_last)
        self.model, self.images, self.variant = model, images, variant
        self.forward = training_module(model, compile="compile" in variant)
        self.optimizer = torch.optim.Adam(model.parameters(), 1e-4)
        began = time.perf_counter()
        self.train_step(), self.train_step(), self.inference()
        self.warm_up = time.perf_counter() - began

    def train_step(self) -> None:
        self.model.train()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled="bf16" in self.variant):
            output = self.forward(self.images)
        loss = self.loss(output)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()

    def inference(self) -> None:
        self.model.eval()
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled="bf16" in self.variant):
            self.forward(self.images)


def timed(step, steps: int) -> float:
    """Images per second of ``steps`` calls."""
    began = time.perf_counter()
    for _ in range(steps):
        step()
    return steps * BATCH / (time.perf_counter() - began)


def network_table(args, gemm: float) -> pd.DataFrame:
    rows = []
    for name in ("FCRN-18 relief", "U-Net ngf 16"):
        train_flops, forward_flops = flops_per_image(name)
        runners = [Runner(name, variant) for variant in args.variants]
        rates = {runner.variant: ([], []) for runner in runners}
        for round_ in range(args.rounds):
            for runner in runners:
                slow = EMULATED_BF16 and "bf16" in runner.variant
                if slow and round_ >= SLOW_ROUNDS:
                    continue
                steps = 1 if slow else args.steps
                rates[runner.variant][0].append(timed(runner.train_step, steps))
                rates[runner.variant][1].append(timed(runner.inference, steps))
        base = statistics.median(rates[args.variants[0]][0])
        for runner in runners:
            train, infer = (statistics.median(r) for r in rates[runner.variant])
            rows.append(
                {
                    "network": name,
                    "variant": runner.variant,
                    "training images/s": round(train, 2),
                    f"vs {args.variants[0]}": f"x{train / base:.2f}",
                    "inference images/s": round(infer, 2),
                    "GFLOP per image (train / infer)": f"{train_flops / 1e9:.2f} / {forward_flops / 1e9:.2f}",
                    "share of GEMM (train / infer)": f"{train * train_flops / 1e9 / gemm:.0%} / {infer * forward_flops / 1e9 / gemm:.0%}",
                    "warm-up s": round(runner.warm_up, 1),
                }
            )
    return pd.DataFrame(rows)


def loader_table(args) -> pd.DataFrame:
    from facade3d.depth.relief_data import ReliefCrops, load_relief_set

    views = load_relief_set(args.relief_set, "train")
    count = min(len(views), args.views)
    rows = []
    for cache in (False, True):
        crops = ReliefCrops(views, augment=True, seed=0, size=(128, 160), cache=cache)
        per_epoch = []
        for epoch in range(3):
            crops.set_epoch(epoch)
            began = time.perf_counter()
            for index in range(count):
                crops[index]
            per_epoch.append(1000 * (time.perf_counter() - began) / count)
        rows.append(
            {
                "depth data loader": "decoded once" if cache else "decoded every epoch",
                "views": count,
                "ms per image, epoch 1": round(per_epoch[0], 2),
                "ms per image, later epochs (median)": round(statistics.median(per_epoch[1:]), 2),
            }
        )
    return pd.DataFrame(rows)


def networks(args) -> None:
    gemm = gemm_rate(args.threads)
    print(
        f"torch {torch.__version__}, {args.threads} threads, CPU capability {torch.backends.cpu.get_cpu_capability()}, "
        f"bf16 {'emulated' if EMULATED_BF16 else 'native'}"
    )
    print(f"fp32 GEMM (2048x2048): {gemm:.1f} GFLOP/s\n")
    print(network_table(args, gemm).to_markdown(index=False))
    if args.relief_set:
        print()
        print(loader_table(args).to_markdown(index=False))


def _training_row(network: str, variant: str, history: list[dict], score: str) -> dict:
    rates = [epoch["images"] / epoch["seconds"] for epoch in history]
    return {
        "network": network,
        "variant": variant,
        "images/s, epoch 1": round(rates[0], 2),
        "images/s, later epochs (median)": round(statistics.median(rates[1:]), 2) if len(rates) > 1 else None,
        f"validation {score} per epoch": " ".join(f"{epoch[f'validation_{score}']:.3f}" for epoch in history),
    }


def variant_options(variant: str) -> dict:
    """The training settings a ``--variants`` name stands for."""
    return {"compile": "compile" in variant, "precision": "bf16" if "bf16" in variant else "fp32"}


def training(args) -> None:
    import tempfile

    from facade3d.depth.network import TrainingSettings, train_fcrn, training_datasets
    from facade3d.segment.network import SegmentationSettings, train_segmentation, training_tensors

    data = dict(item.split("=", 1) for item in args.segmentation_data)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for variant in args.variants if "depth" in args.networks else ():
            settings = TrainingSettings(
                target="relief", epochs=args.epochs, learning_rate=1e-4, threads=args.threads, relief_crop=(128, 160),
                **variant_options(variant),
            )  # fmt: skip
            train, validation, record = training_datasets(args.relief_set, settings)
            result = train_fcrn(train, validation, Path(scratch) / f"depth-{variant}.pt", settings, record, torch.device("cpu"))
            rows.append(_training_row("FCRN-18 relief", variant, result["history"], "relief_rmse_off_wall"))
        for variant in args.variants if "segmentation" in args.networks else ():
            settings = SegmentationSettings(
                model="unet_ce", ngf=16, epochs=args.epochs, batch_size=8, learning_rate=5e-4, beta1=0.9,
                class_weighting="median_frequency", short_side=288, threads=args.threads, **variant_options(variant),
            )  # fmt: skip
            train, validation, record = training_tensors(data, settings)
            result = train_segmentation(train, validation, Path(scratch) / f"seg-{variant}.pt", settings, record, torch.device("cpu"))
            rows.append(_training_row("U-Net ngf 16", variant, result["history"], "mean_iou"))
    print(f"torch {torch.__version__}, {args.threads} threads; {args.epochs} epochs each, one training after another\n")
    print(pd.DataFrame(rows).to_markdown(index=False))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    net = commands.add_parser("networks", help="training steps and forward passes of each variant, side by side")
    net.add_argument("--rounds", type=int, default=7)
    net.add_argument("--steps", type=int, default=2, help="steps per variant and round")
    net.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    net.add_argument("--relief-set", help="a relief training set (rule relief_training_set) to time the data loader on")
    net.add_argument("--views", type=int, default=200, help="views of the relief set the loader reads per epoch")
    net.set_defaults(run=networks)
    train = commands.add_parser("training", help="each network trained once per variant: speed and validation scores")
    train.add_argument("--networks", nargs="+", default=["depth", "segmentation"], choices=["depth", "segmentation"])
    train.add_argument("--relief-set", help="a relief training set with train and val parts (depth)")
    train.add_argument("--segmentation-data", nargs="+", default=[], metavar="LAYOUT=DIR", help="datasets with train and val parts")
    train.add_argument("--epochs", type=int, default=4)
    train.add_argument("--variants", nargs="+", default=["eager", "compile"], choices=TRAINING_VARIANTS)
    train.set_defaults(run=training)
    for command in (net, train):
        command.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    args.run(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
