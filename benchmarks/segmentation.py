"""Facade segmentation benchmarks (prints tables; not a test).

    .venv/bin/python benchmarks/segmentation.py timing [--ngf 64 32 16] [--steps 3]
        seconds per training iteration (batch 4, 256x256) of pix2pix and unet_ce on this machine
    .venv/bin/python benchmarks/segmentation.py compare --weights A.pt [B.pt ...] \
            --data labelmefacade /path/to/labelmefacade --data cmp /path/to/cmp_facade_base [--json out.json]
        test-split pixel accuracy, mean IoU and window / door IoU of each checkpoint on each dataset
        (labels mapped onto the checkpoint's scheme; test split of facade3d.segment.datasets.load_split);
        --inference tiles square runs a native-aspect model both ways (square: stretched to 256x256)
    .venv/bin/python benchmarks/segmentation.py paired --weights A.pt B.pt [--data-root ../shared/data] \
            [--synthetic LAYOUT=DIR ...] [--draws 2000]
        B against A on every test split, image by image: pixel accuracy, mean IoU, window and door IoU
        of each, B - A, and the 95 % interval of B - A over test sets drawn from the split's images
        with replacement (a paired bootstrap), so a difference can be told from the choice of images
    .venv/bin/python benchmarks/segmentation.py styles [--weights W] [--seeds 7001 7002] [--inference tiles square]
        unseen facades of the generalization recipe (every style), rendered and rectified onto their
        true wall corners: building IoU and openings found (IoU >= 0.5) on the facade grid, per style
    .venv/bin/python benchmarks/segmentation.py demo [--samples config/samples.tsv] [--results results]
        a campaign's segment outputs (results/<facade>/labels.png) against the exact labels beside
        each photo, on the facade grid: pixel accuracy, building / window / door IoU, and opening
        instances (window and door components, IoU >= 0.5) found of the true ones
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from tabulate import tabulate

from facade3d.checkpoint import SHIPPED_SEGMENTATION
from facade3d.classes import ETRIMS
from facade3d.elements import find_elements
from facade3d.grid import FacadeGrid
from facade3d.samples import oracle_labels_path, read_sample_sheet, row_images
from facade3d.segment.datasets import load_split
from facade3d.segment.evaluation import evaluate, test_splits
from facade3d.segment.metrics import scores
from facade3d.segment.network import SegmentationSettings, Segmenter, load_segmenter, pix2pix_step
from facade3d.segment.pix2pix import GANLoss, NLayerDiscriminator, palette_targets


def timing(args: argparse.Namespace) -> None:
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    images = torch.rand(4, 3, 256, 256) * 2 - 1
    labels = torch.randint(0, len(ETRIMS.names), (4, 256, 256))
    rows = []
    for ngf in args.ngf:
        row = [ngf]
        for kind in ("pix2pix", "unet_ce"):
            settings = SegmentationSettings(model=kind, ngf=ngf, ndf=ngf)
            model = Segmenter(kind, ETRIMS, ngf).train()
            optimizer = torch.optim.Adam(model.parameters(), lr=settings.learning_rate, betas=(0.5, 0.999))
            if kind == "pix2pix":
                discriminator = NLayerDiscriminator(6, ngf).train()
                optimizer_d = torch.optim.Adam(discriminator.parameters(), lr=settings.learning_rate, betas=(0.5, 0.999))
                gan, targets = GANLoss("vanilla"), palette_targets(labels, ETRIMS)

                def step():
                    pix2pix_step(model, discriminator, optimizer, optimizer_d, gan, images, targets, 100.0)
            else:

                def step():
                    loss = torch.nn.functional.cross_entropy(model(images), labels)
                    optimizer.zero_grad()
                    loss.backward()
                    optimizer.step()

            step()  # warm-up
            began = time.perf_counter()
            for _ in range(args.steps):
                step()
            row.append((time.perf_counter() - began) / args.steps)
        rows.append(row + [sum(p.numel() for p in Segmenter("pix2pix", ETRIMS, ngf).parameters())])
    print(tabulate(rows, headers=["ngf", "pix2pix s/iter (G + D, ndf = ngf)", "unet_ce s/iter", "generator parameters"], floatfmt=".2f"))
    print(f"batch 4, 256x256, {torch.get_num_threads()} threads, device cpu")


def models(weights: list[str], inference: list[str] | None):
    """(label, model) of each checkpoint, run as it was trained or in each ``inference`` mode asked."""
    for path in weights:
        model, payload = load_segmenter(path, device=torch.device("cpu"))
        trained = model.short_side
        for mode in inference or ["tiles" if trained else "square"]:
            if mode == "tiles" and not trained:
                raise SystemExit(f"{path}: a square model has no native-aspect size for tiles")
            model.short_side = trained if mode == "tiles" else None
            arch = payload["architecture"]
            yield f"{Path(path).name} ({arch['model']} ngf {arch['ngf']}, {mode})", model


def compare(args: argparse.Namespace) -> None:
    results, rows = {}, []
    for label, model in models(args.weights, args.inference):
        for layout, root in args.data:
            test = load_split(layout, root, args.seed)["test"]
            result = evaluate(model, test, args.max_images)
            results[f"{label}|{layout}"] = result
            rows.append(
                [
                    label,
                    layout,
                    result["images"],
                    result["pixel_accuracy"],
                    result["mean_iou"],
                    result["iou"].get("window"),
                    result["iou"].get("door"),
                    result["mse_rgb"],
                ]
            )
    print(
        tabulate(
            rows,
            headers=["model", "test set", "images", "pixel acc.", "mean IoU", "IoU window", "IoU door", "MSE rgb [0,1]"],
            floatfmt=".3f",
            missingval="-",
        )
    )
    print("mean IoU: classes in the truth, 'various' left out (eTRIMS' 8 classes); CMP's background pixels left out")
    if args.json:
        with open(args.json, "w") as out:
            json.dump(results, out, indent=2)


def demo(args: argparse.Namespace) -> None:
    from facade3d.segment.metrics import confusion_matrix, scores

    rows, found, true_total, predicted_total = [], 0, 0, 0
    for facade, row in read_sample_sheet(args.samples).iterrows():
        folder = args.results / facade
        truth_path = oracle_labels_path(row_images(row)[0])
        if not (folder / "labels.png").is_file() or not truth_path.is_file():
            continue
        grid = FacadeGrid.load(folder / "rectify.json", folder / "depth.json")
        truth = grid.resample(np.array(Image.open(truth_path)), fill=ETRIMS.index("various")).astype(np.uint8)
        predicted = np.array(Image.open(folder / "labels.png"))
        result = scores(confusion_matrix(truth, predicted, len(ETRIMS.names)), ETRIMS)
        true_openings, predicted_openings = (find_elements(labels, ETRIMS)[1] for labels in (truth, predicted))
        matched = opening_matches(true_openings, predicted_openings)
        found, true_total, predicted_total = found + matched, true_total + true_openings.max(), predicted_total + predicted_openings.max()
        rows.append(
            [
                facade,
                result["pixel_accuracy"],
                *(result["iou"].get(c) for c in ("building", "window", "door")),
                f"{matched} of {true_openings.max()} ({predicted_openings.max()} predicted)",
            ]
        )
    print(
        tabulate(
            rows,
            headers=["facade", "pixel acc.", "IoU building", "IoU window", "IoU door", "openings found (IoU >= 0.5)"],
            floatfmt=".3f",
            missingval="-",
        )
    )
    print(f"opening recall {found} / {true_total}, precision {found} / {predicted_total}")


def styles(args: argparse.Namespace) -> None:
    from facade3d.rectify import rectify_from_corners
    from facade3d.segment.metrics import confusion_matrix, scores
    from facade3d.segment.network import predict, upsample_labels
    from facade3d.synth.campaign import read_generator
    from facade3d.synth.training import render_drawn_facades

    generator = read_generator(args.recipe)
    facades = []
    for seed in args.seeds:
        for name, spec, camera, rendering, wall in render_drawn_facades(generator, seed, tuple(args.photo)):
            corners, _ = camera.project(wall.corners())
            rect = rectify_from_corners(";".join(f"{x:.2f},{y:.2f}" for x, y in corners), max_size=max(args.photo))
            facades.append((f"{seed}/{name}", spec["style"], rect.warp(rendering.photo), rect.warp(rendering.labels, nearest=True, fill=0)))
    rows, totals = [], {}
    for label, model in models(args.weights, args.inference):
        for facade, style, image, truth in facades:
            grid_truth = upsample_labels(truth, (256, 256))
            predicted = upsample_labels(predict(model, image)[0], (256, 256))
            result = scores(confusion_matrix(grid_truth, predicted, len(ETRIMS.names)), ETRIMS)
            true_openings, predicted_openings = (find_elements(labels, ETRIMS)[1] for labels in (grid_truth, predicted))
            matched = opening_matches(true_openings, predicted_openings)
            rows.append(
                [
                    label,
                    facade,
                    style,
                    result["iou"]["building"],
                    result["iou"]["window"],
                    result["iou"]["door"],
                    f"{matched} of {true_openings.max()} ({predicted_openings.max()} predicted)",
                ]
            )
            total = totals.setdefault((label, style), [0, 0, []])
            total[0], total[1] = total[0] + matched, total[1] + int(true_openings.max())
            total[2].append(result["iou"]["building"])
    print(
        tabulate(
            rows,
            headers=["model", "facade", "style", "IoU building", "IoU window", "IoU door", "openings found (IoU >= 0.5)"],
            floatfmt=".3f",
            missingval="-",
        )
    )
    print(
        tabulate(
            [[label, style, min(t[2]), f"{t[0]} / {t[1]} ({t[0] / max(t[1], 1):.0%})"] for (label, style), t in sorted(totals.items())],
            headers=["model", "style", "worst IoU building", "openings found"],
            floatfmt=".3f",
        )
    )
    print(
        f"seeds {args.seeds}, photos {args.photo[0]}x{args.photo[1]}, rectified onto the true wall corners, scored on the 256x256 facade grid"
    )


def paired(args: argparse.Namespace) -> None:
    first, second = (load_segmenter(w)[0] for w in args.weights)
    if first.scheme.names != second.scheme.names:
        raise SystemExit(f"{args.weights[0]} and {args.weights[1]} do not label the same classes")
    synthetic = dict(item.split("=", 1) for item in args.synthetic or [])
    void = ("various",) if first.scheme.names == ETRIMS.names else ()
    rng = np.random.default_rng(args.seed)
    rows = []
    for split, records in test_splits(args.data_root, synthetic, args.split_seed).items():
        confusions = np.array([[evaluate(model, [record])["confusion"] for record in records] for model in (first, second)])
        draws = [np.bincount(rng.integers(0, len(records), len(records)), minlength=len(records)) for _ in range(args.draws)]
        totals = [scores(c.sum(axis=0), first.scheme, void) for c in confusions]
        resampled = [[scores(np.tensordot(w, c, 1), first.scheme, void) for c in confusions] for w in draws]
        for name, measure in PAIRED_MEASURES.items():
            a, b = (measure(total) for total in totals)
            spread = np.array([measure(of_second) - measure(of_first) for of_first, of_second in resampled])
            known = spread[~np.isnan(spread)]
            interval = "—" if not known.size else "{:+.3f} .. {:+.3f}".format(*np.percentile(known, [2.5, 97.5]))
            rows.append([split, len(records), name, a, b, b - a, interval])
    headers = ["test split", "images", "score", Path(args.weights[0]).name, Path(args.weights[1]).name, "B - A", "95 % interval of B - A"]
    print(tabulate(rows, headers=headers, floatfmt=".3f"))
    print(
        f"{args.draws} paired bootstrap draws over each split's images (seed {args.seed}); tiles and mirror image as the workflow runs them"
    )


def class_iou(name: str):
    """The IoU of class ``name`` in :func:`~facade3d.segment.metrics.scores` (NaN where the class is in neither)."""
    return lambda s: float("nan") if s["iou"][name] is None else s["iou"][name]


PAIRED_MEASURES = {
    "pixel accuracy": lambda s: s["pixel_accuracy"],
    "mean IoU": lambda s: s["mean_iou"],
    "window IoU": class_iou("window"),
    "door IoU": class_iou("door"),
}


def opening_matches(truth: np.ndarray, predicted: np.ndarray) -> int:
    """True instances (ids 1.. in an instance map) with a predicted one of IoU >= 0.5 (one-to-one: IoU > 0.5 is unique)."""
    matched = 0
    for k in range(1, truth.max() + 1):
        mask = truth == k
        for j in np.unique(predicted[mask]):
            if j and (mask & (predicted == j)).sum() / (mask | (predicted == j)).sum() >= 0.5:
                matched += 1
                break
    return matched


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    t = commands.add_parser("timing")
    t.add_argument("--ngf", type=int, nargs="+", default=[64, 32, 16])
    t.add_argument("--steps", type=int, default=3)
    t.add_argument("--threads", type=int, default=2)
    t.set_defaults(run=timing)
    c = commands.add_parser("compare")
    c.add_argument("--weights", nargs="+", required=True)
    c.add_argument("--data", nargs=2, action="append", metavar=("LAYOUT", "DIR"), required=True)
    c.add_argument("--seed", type=int, default=2100, help="split seed (as in training)")
    c.add_argument("--max-images", type=int, help="first N test images only")
    c.add_argument("--json")
    c.set_defaults(run=compare)
    c.add_argument("--inference", nargs="+", choices=["tiles", "square"], help="run each model these ways (default: as trained)")
    pa = commands.add_parser("paired")
    pa.add_argument("--weights", nargs=2, required=True, metavar=("A", "B"))
    pa.add_argument("--data-root", default="../shared/data")
    pa.add_argument("--synthetic", action="append", metavar="LAYOUT=DIR", help="synthetic sets whose test parts are compared too")
    pa.add_argument("--split-seed", type=int, default=2100, help="split seed (as in training)")
    pa.add_argument("--draws", type=int, default=2000)
    pa.add_argument("--seed", type=int, default=0, help="seed of the bootstrap draws")
    pa.set_defaults(run=paired)
    st = commands.add_parser("styles")
    st.add_argument("--weights", nargs="+", default=[str(SHIPPED_SEGMENTATION)])
    st.add_argument("--recipe", default="resources/generalization_campaign.v2.yaml")
    st.add_argument("--seeds", type=int, nargs="+", default=[7001, 7002])
    st.add_argument("--photo", type=int, nargs=2, default=[1024, 768], metavar=("WIDTH", "HEIGHT"))
    st.add_argument("--inference", nargs="+", choices=["tiles", "square"])
    st.set_defaults(run=styles)
    d = commands.add_parser("demo")
    d.add_argument("--samples", default="config/samples.tsv")
    d.add_argument("--results", type=Path, default=Path("results"))
    d.set_defaults(run=demo)
    args = parser.parse_args(argv)
    args.run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
