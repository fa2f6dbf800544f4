"""The ``facade3d`` command: the library's steps outside a campaign.

    facade3d depth IMAGE... --weights W [--out DIR] [--size H W]
    facade3d check-inputs [--samples config/samples.tsv] [--crs EPSG:2100]
    facade3d segment IMAGE... --weights W [--out DIR] [--reference]
    facade3d train-segmentation --data LAYOUT DIR [--data ...] --weights W [--model pix2pix|unet_ce] [--ngf N] [--epochs N]
    facade3d eval-segmentation --dataset DIR --layout cmp|labelmefacade|ruemonge|synthetic --weights W [--json F]
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .errors import InputError, InputErrors


def _depth(args: argparse.Namespace) -> int:
    from .depth.facade import preview
    from .checkpoint import pick_device
    from .depth.network import NETWORK_SIZES, load_fcrn, predict_depth
    from .exchange import read_rgb, write_json, write_npy, write_png

    model, checkpoint = load_fcrn(args.weights, device=pick_device(args.device))
    for image_path in args.images:
        image = read_rgb(image_path)
        size = tuple(args.size) if args.size else image.shape[:2]
        depth = predict_depth(model, image, size)
        out = Path(args.out) / Path(image_path).stem
        write_npy(out / "depth.npy", depth)
        write_png(out / "depth.png", preview(depth))
        write_json(out / "depth.json", {
            "source": "network", "image": str(image_path), "size": list(size), "network": NETWORK_SIZES,
            "weights": str(args.weights), "weights_sha256": checkpoint["sha256"], "architecture": checkpoint["architecture"],
            "units": "relative (depth / its median): no control points to fit a scale" if checkpoint.get("target") == "relative" else "metres",
        })
        print(f"{image_path}: {out / 'depth.npy'}")
    return 0


def _check_inputs(args: argparse.Namespace) -> int:
    from .samples import check_campaign, read_sample_sheet

    sheet = read_sample_sheet(args.samples)
    check_campaign(sheet, args.samples, args.crs, decode=True)
    print(f"{args.samples}: {len(sheet)} facade(s), inputs ok")
    return 0


def _segment(args: argparse.Namespace) -> int:
    from .exchange import read_rgb, write_png
    from .checkpoint import pick_device
    from .segment.network import load_segmenter, predict_labels, upsample_labels

    model, _ = load_segmenter(args.weights, device=pick_device(args.device), reference=args.reference, scheme=args.scheme)
    out = Path(args.out)
    for image_path in args.images:
        image = read_rgb(image_path)
        labels = predict_labels(model, image)
        full = upsample_labels(labels, image.shape[:2])
        stem = Path(image_path).stem
        write_png(out / f"{stem}_labels.png", labels)
        write_png(out / f"{stem}_labels_rgb.png", model.scheme.colorize(labels))
        write_png(out / f"{stem}_labels_full.png", full)
        write_png(out / f"{stem}_labels_full_rgb.png", model.scheme.colorize(full))
        print(f"{image_path}: {out / f'{stem}_labels.png'} ({model.scheme.name} indices, 256x256; _full: {image.shape[1]}x{image.shape[0]})")
    return 0


def _train_segmentation(args: argparse.Namespace) -> int:
    from .classes import SCHEMES
    from .segment.datasets import load_split
    from .checkpoint import pick_device
    from .segment.network import SegmentationSettings, train_segmentation
    from .segment.train_data import Augment, SegmentationTensors

    logging.getLogger("facade3d").setLevel(logging.INFO)  # per-epoch progress
    settings = SegmentationSettings(model=args.model, ngf=args.ngf, ndf=args.ndf or args.ngf, gan_mode=args.gan_mode, epochs=args.epochs,
                                    batch_size=args.batch_size, scheme=args.scheme, seed=args.seed, threads=args.threads)
    parts: dict[str, list] = {"train": [], "val": []}
    described = []
    for layout, root in args.data:
        split = load_split(layout, root, args.seed)
        for part in parts:
            parts[part] += split[part]
        described.append({"layout": layout, "root": str(root), "split_seed": args.seed, **{part: len(split[part]) for part in split}})
    scheme = SCHEMES[args.scheme]
    augment = Augment()
    train = SegmentationTensors(parts["train"], scheme, augment, seed=args.seed)
    validation = SegmentationTensors(parts["val"], scheme)
    result = train_segmentation(train, validation, args.weights, settings,
                                {"datasets": described, "augment": repr(augment), "train": train.describe()}, pick_device(args.device))
    print(f"{args.weights}: epoch {result['selected_epoch']} of {settings.epochs} kept ({result['history'][-1]})")
    return 0


def _eval_segmentation(args: argparse.Namespace) -> int:
    from tabulate import tabulate

    from .exchange import write_json
    from .segment.datasets import load_split
    from .segment.evaluation import evaluate
    from .checkpoint import pick_device
    from .segment.network import load_segmenter

    model, _ = load_segmenter(args.weights, device=pick_device(args.device), reference=args.reference, scheme=args.scheme)
    records = load_split(args.layout, args.dataset, args.seed)[args.split]
    result = evaluate(model, records, args.max_images)
    rows = [[name, result["pixels"][name], result["iou"][name]] for name in model.scheme.names]
    print(tabulate(rows, headers=["class", "true pixels", "IoU"], floatfmt=".3f", missingval="-"))
    print(f"{args.layout} {args.split} ({result['images']} images): pixel accuracy {result['pixel_accuracy']:.3f}, "
          f"mean IoU {result['mean_iou']:.3f}, colour MSE {result['mse_rgb']:.4f} ([0, 1] scale)")
    if args.json:
        write_json(args.json, {"weights": str(args.weights), "dataset": str(args.dataset), "layout": args.layout, "split": args.split, **result})
    return 0


def _compare_runs(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from .deviation import comparison_markdown, write_text

    results = {}
    for entry in args.runs:
        name, _, folder = entry.partition("=")
        if not folder:
            raise ValueError(f"{entry!r}: give NAME=RESULTS_DIR")
        records = sorted(Path(folder).glob("*/deviation.json"))
        if not records:
            raise InputError(folder, "no */deviation.json in it (a results folder after the evaluate rule)")
        results[name] = {p.parent.name: json.loads(p.read_text())["model"][args.measure] for p in records}
    text = (f"# Configurations side by side: model deviation {args.measure} (metres)\n\n"
            + comparison_markdown(results, tuple(args.statistics)))
    print(text)
    if args.out:
        write_text(args.out, text)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="facade3d", description="facade3d steps outside a campaign")
    commands = parser.add_subparsers(dest="command", required=True)
    depth = commands.add_parser("depth", help="single-image depth (FCRN) of photos")
    depth.add_argument("images", nargs="+", help="photos (ideally rectified facades)")
    depth.add_argument("--weights", required=True, help="FCRN checkpoint (facade3d format)")
    depth.add_argument("--out", default="depth", help="output folder; one subfolder per photo (default: depth)")
    depth.add_argument("--size", type=int, nargs=2, metavar=("HEIGHT", "WIDTH"), help="output size (default: the photo's)")
    depth.add_argument("--device", default="auto", help="torch device (default: the GPU when torch sees one)")
    depth.set_defaults(run=_depth)
    check = commands.add_parser("check-inputs", help="check a sample sheet and every file it names")
    check.add_argument("--samples", default="config/samples.tsv")
    check.add_argument("--crs", default="EPSG:2100")
    check.set_defaults(run=_check_inputs)
    segment = commands.add_parser("segment", help="facade segmentation (Pix2Pix / U-Net) of photos")
    segment.add_argument("images", nargs="+", help="photos (ideally rectified facades)")
    segment.add_argument("--weights", required=True, help="segmentation checkpoint (facade3d format)")
    segment.add_argument("--out", default="segment", help="output folder (default: segment): <stem>_labels.png (256x256 class indices), "
                         "<stem>_labels_rgb.png (palette), <stem>_labels_full[_rgb].png (the photo's size)")
    segment.add_argument("--reference", action="store_true", help="also accept a reference pix2pix latest_net_G.pth (unet_256, batch norm)")
    segment.add_argument("--scheme", default="etrims", help="palette a --reference generator paints (default: etrims)")
    segment.add_argument("--device", default="auto", help="torch device (default: the GPU when torch sees one)")
    segment.set_defaults(run=_segment)
    train = commands.add_parser("train-segmentation", help="train a segmentation network on labelled facades")
    train.add_argument("--data", nargs=2, action="append", required=True, metavar=("LAYOUT", "DIR"),
                       help="a dataset: layout cmp, labelmefacade, ruemonge or synthetic, and its folder (repeatable); train and val parts are used")
    train.add_argument("--weights", required=True, help="checkpoint to write (resumes from <weights>.partial)")
    train.add_argument("--model", default="pix2pix", choices=["pix2pix", "unet_ce"])
    train.add_argument("--ngf", type=int, default=64, help="generator width (default 64, the reference's)")
    train.add_argument("--ndf", type=int, help="discriminator width (default: ngf)")
    train.add_argument("--gan-mode", default="vanilla", choices=["vanilla", "lsgan"])
    train.add_argument("--epochs", type=int, default=200)
    train.add_argument("--batch-size", type=int, default=4)
    train.add_argument("--scheme", default="etrims", help="output class scheme (labels are mapped onto it)")
    train.add_argument("--seed", type=int, default=2100, help="seed of the split, initial weights and augmentation")
    train.add_argument("--threads", type=int, default=2)
    train.add_argument("--device", default="auto")
    train.set_defaults(run=_train_segmentation)
    evaluate = commands.add_parser("eval-segmentation", help="scores of a segmentation network on a labelled dataset's split")
    evaluate.add_argument("--dataset", required=True, help="dataset folder")
    evaluate.add_argument("--layout", required=True, choices=["cmp", "labelmefacade", "ruemonge", "synthetic"])
    evaluate.add_argument("--weights", required=True)
    evaluate.add_argument("--split", default="test", choices=["train", "val", "test"], help="part of the fixed split (default: test)")
    evaluate.add_argument("--seed", type=int, default=2100, help="split seed (as in training)")
    evaluate.add_argument("--max-images", type=int, help="first N images of the split only")
    evaluate.add_argument("--json", help="also write the scores (per-class IoU, confusion matrix) here")
    evaluate.add_argument("--reference", action="store_true", help="also accept a reference pix2pix latest_net_G.pth")
    evaluate.add_argument("--scheme", default="etrims", help="palette a --reference generator paints")
    evaluate.add_argument("--device", default="auto")
    evaluate.set_defaults(run=_eval_segmentation)
    compare = commands.add_parser("compare-runs", help="deviation of several runs side by side (e.g. oracle vs network, Delaunay vs Poisson)")
    compare.add_argument("runs", nargs="+", metavar="NAME=RESULTS_DIR", help="a run's name and its results folder")
    compare.add_argument("--measure", default="to_truth", choices=["to_survey", "to_truth", "wall_to_survey", "wall_to_truth"])
    compare.add_argument("--statistics", nargs="+", default=["mean_m", "rms_m", "p95_m", "max_m"])
    compare.add_argument("--out", help="also write the markdown table here")
    compare.set_defaults(run=_compare_runs)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.run(args)
    except (InputError, InputErrors, ValueError) as exc:
        print(f"facade3d {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
