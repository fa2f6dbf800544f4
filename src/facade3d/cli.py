"""The ``facade3d`` command: the library's steps outside a campaign.

facade3d depth IMAGE... --weights W [--facade-size W_M H_M] [--camera S_M T_M D_M] [--out DIR] [--size H W]
facade3d check-inputs [--samples config/samples.tsv] [--crs EPSG:2100] [--method resection|similarity]
facade3d segment IMAGE... [--weights W] [--out DIR] [--reference]
facade3d train-segmentation --data LAYOUT DIR [--data ...] [--repeat LAYOUT N] [--partial-label LAYOUT CLASS C1,C2] [--compile] --weights W [--model pix2pix|unet_ce] [--ngf N] [--epochs N]
facade3d eval-segmentation [--weights W] [--data-root DIR] [--synthetic LAYOUT=DIR] | [--dataset DIR --layout L] [--json F]
facade3d fetch-data [--data-root DIR] [--dataset cmp labelmefacade] [--url NAME=URL]
facade3d ship-segmentation --weights W --out resources/models/segmentation-vN.pt [--data-root DIR] [--synthetic LAYOUT=DIR]
facade3d eval-depth --weights W [--relief-set DIR] [--part test]
facade3d ship-depth --weights W --out resources/models/depth-relief-vN.pt [--relief-set DIR]
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .checkpoint import SHIPPED_SEGMENTATION
from .errors import InputError, InputErrors
from .segment.datasets import LAYOUTS

NO_MIRROR_HELP = "each tile alone, not averaged with its mirror image (half the network's time; the default averages both)"


def _depth(args: argparse.Namespace) -> int:
    from .checkpoint import pick_device
    from .depth.facade import preview
    from .depth.network import NETWORK_SIZES, load_fcrn, predict_depth
    from .exchange import read_rgb, write_json, write_npy, write_png

    model, checkpoint = load_fcrn(args.weights, device=pick_device(args.device))
    relief = checkpoint.get("target") == "relief"
    if relief and not args.facade_size:
        raise InputError(args.weights, "a relief model: give each image's façade size with --facade-size WIDTH_M HEIGHT_M")
    if relief and model.view_slopes and not args.camera:
        raise InputError(
            args.weights,
            "this relief model reads how obliquely the camera saw the façade: give the camera's place with --camera S_M T_M D_M "
            "(metres from the façade's left edge, up from its bottom edge, out from the wall)",
        )
    for image_path in args.images:
        image = read_rgb(image_path)
        size = tuple(args.size) if args.size else image.shape[:2]
        if relief:
            from .depth.relief import facade_relief

            depth = facade_relief(model, image, tuple(args.facade_size), size, tuple(args.camera) if args.camera else None)
        else:
            depth = predict_depth(model, image, size)
        out = Path(args.out) / Path(image_path).stem
        write_npy(out / "depth.npy", depth)
        write_png(out / "depth.png", preview(depth))
        write_json(
            out / "depth.json",
            {
                "source": "network",
                "image": str(image_path),
                "size": list(size),
                "network": NETWORK_SIZES,
                "weights": str(args.weights),
                "weights_sha256": checkpoint["sha256"],
                "architecture": checkpoint["architecture"],
                "units": {
                    "relative": "relative (depth / its median): no control points to fit a scale",
                    "relief": "relief: metres behind the façade plane (recess positive, proud negative)",
                }.get(checkpoint.get("target"), "metres"),
            },
        )
        print(f"{image_path}: {out / 'depth.npy'}")
    return 0


def _check_inputs(args: argparse.Namespace) -> int:
    from .gcp import MIN_CONTROL_POINTS, RESECTION_MIN_POINTS
    from .samples import check_campaign, read_sample_sheet

    sheet = read_sample_sheet(args.samples)
    minimum = RESECTION_MIN_POINTS if args.method == "resection" else MIN_CONTROL_POINTS
    check_campaign(sheet, args.samples, args.crs, min_control_points=minimum, decode=True)
    print(f"{args.samples}: {len(sheet)} facade(s), inputs ok")
    return 0


def _segment(args: argparse.Namespace) -> int:
    from .checkpoint import pick_device
    from .exchange import read_rgb, write_png
    from .segment.network import load_segmenter, predict_labels, upsample_labels

    model, _ = load_segmenter(args.weights, device=pick_device(args.device), reference=args.reference, scheme=args.scheme)
    out = Path(args.out)
    for image_path in args.images:
        image = read_rgb(image_path)
        labels = predict_labels(model, image, mirror=not args.no_mirror)
        full = upsample_labels(labels, image.shape[:2])
        stem = Path(image_path).stem
        write_png(out / f"{stem}_labels.png", labels)
        write_png(out / f"{stem}_labels_rgb.png", model.scheme.colorize(labels))
        write_png(out / f"{stem}_labels_full.png", full)
        write_png(out / f"{stem}_labels_full_rgb.png", model.scheme.colorize(full))
        print(
            f"{image_path}: {out / f'{stem}_labels.png'} ({model.scheme.name} indices, 256x256; _full: {image.shape[1]}x{image.shape[0]})"
        )
    return 0


def _partial_labels(triples: list[list[str]]) -> dict[str, dict[str, list[str]]]:
    """``--partial-label LAYOUT CLASS C1,C2`` options as :class:`SegmentationSettings`' ``partial_labels``."""
    labels: dict[str, dict[str, list[str]]] = {}
    for layout, name, members in triples:
        labels.setdefault(layout, {})[name] = [m for m in members.split(",") if m]
    return labels


def _train_segmentation(args: argparse.Namespace) -> int:
    from .checkpoint import pick_device
    from .segment.network import SegmentationSettings, train_segmentation, training_tensors

    logging.getLogger("facade3d").setLevel(logging.INFO)  # per-epoch progress
    data = dict(args.data)
    if len(data) < len(args.data):
        raise InputError("--data", "a layout is given twice")
    settings = SegmentationSettings(
        model=args.model,
        ngf=args.ngf,
        ndf=args.ndf or args.ngf,
        gan_mode=args.gan_mode,
        epochs=args.epochs,
        batch_size=args.batch_size,
        scheme=args.scheme,
        seed=args.seed,
        threads=args.threads,
        repeat={layout: int(times) for layout, times in args.repeat or []},
        partial_labels=_partial_labels(args.partial_label or []),
        compile=args.compile,
    )
    train, validation, record = training_tensors(data, settings)
    result = train_segmentation(train, validation, args.weights, settings, record, pick_device(args.device))
    print(f"{args.weights}: epoch {result['selected_epoch']} of {settings.epochs} kept ({result['history'][-1]})")
    return 0


def _split_records(args: argparse.Namespace) -> dict:
    """{name: records} of the datasets an evaluation names: one (--dataset, --layout) or every test split found."""
    from .segment.datasets import load_split
    from .segment.evaluation import test_splits

    if args.dataset:
        if not args.layout:
            raise InputError(args.dataset, "--dataset needs --layout")
        return {args.layout: load_split(args.layout, args.dataset, args.seed)[args.split]}
    synthetic = dict(item.split("=", 1) for item in args.synthetic or [])
    found = test_splits(args.data_root, synthetic, args.seed)
    if not found:
        raise InputError(
            args.data_root or "--data-root", "no dataset found (give --data-root with the layout of docs/data.md, or --dataset)"
        )
    return found


def _score_table(results: dict, scheme) -> str:
    from tabulate import tabulate

    rows = [
        [name, r["images"], r["pixel_accuracy"], r["mean_iou"], *(r["iou"].get(c) for c in scheme.names)] for name, r in results.items()
    ]
    return tabulate(rows, headers=["test split", "images", "pixel acc.", "mean IoU", *scheme.names], floatfmt=".3f", missingval="-")


def _eval_segmentation(args: argparse.Namespace) -> int:
    from .checkpoint import pick_device
    from .exchange import write_json
    from .segment.evaluation import evaluate
    from .segment.network import load_segmenter

    model, _ = load_segmenter(args.weights, device=pick_device(args.device), reference=args.reference, scheme=args.scheme)
    mirror = not args.no_mirror
    results = {name: evaluate(model, records, args.max_images, mirror) for name, records in _split_records(args).items()}
    print(_score_table(results, model.scheme))
    print("mean IoU: classes in the truth" + (", 'various' left out (eTRIMS' 8 classes)" if model.scheme.name == "etrims" else ""))
    if args.json:
        write_json(args.json, {"weights": str(args.weights), "split": args.split, "mirror": mirror, "results": results})
    return 0


def _fetch_data(args: argparse.Namespace) -> int:
    from .fetch import fetch, read_sources

    sources = read_sources(args.sources) if args.sources else read_sources()
    urls = dict(item.split("=", 1) for item in args.url or [])
    unknown = sorted((set(args.dataset or []) | set(urls)) - set(sources))
    if unknown:
        raise InputError(args.sources or "resources/data/sources.yaml", f"no dataset {', '.join(unknown)}; known: {', '.join(sources)}")
    for name in args.dataset or list(sources):
        done = fetch(sources[name], args.data_root, urls.get(name))
        extra = f", {done['unlisted']} files beyond the manifest kept" if done["unlisted"] else ""
        print(f"{name}: {done['status']} in {done['folder']} ({done['files']} files verified{extra}); licence: {sources[name].licence}")
    return 0


def _training_class_weights(payload: dict, args: argparse.Namespace) -> list[float]:
    """The median-frequency weights a checkpoint was trained with, computed again from its training
    parts (the same datasets, split seed and resizing: the same numbers)."""
    from .classes import SCHEMES
    from .segment.datasets import DATA_FOLDERS, load_split
    from .segment.train_data import SegmentationTensors

    data, settings = payload["training"]["data"], payload["training"]["settings"]
    roots = {layout: Path(args.data_root, folder) for layout, folder in DATA_FOLDERS.items()}
    roots.update(dict(item.split("=", 1) for item in args.synthetic or []))
    missing = [layout for layout in data["datasets"] if layout not in roots]
    if missing:
        raise InputError(
            args.weights, f"trained on {', '.join(missing)}: give them with --synthetic LAYOUT=DIR to recompute its class weights"
        )
    records = [r for layout in data["datasets"] for r in load_split(layout, roots[layout], data["split_seed"])["train"]]
    scheme = SCHEMES[settings["scheme"]]
    weights = SegmentationTensors(records, scheme, short_side=settings["short_side"]).class_weights()
    return weights.tolist()[: len(scheme.names)]


def _commit() -> str | None:
    """The checkout's commit (recorded in a shipped model's provenance), None outside git."""
    import subprocess

    return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip() or None


def _ship_segmentation(args: argparse.Namespace) -> int:

    from .checkpoint import ship_checkpoint
    from .segment.evaluation import evaluate
    from .segment.network import KIND, load_segmenter

    model, payload = load_segmenter(args.weights)
    settings = payload["training"]["settings"]
    if settings.get("class_weighting") == "median_frequency" and model.class_weights is None:
        model.class_weights = _training_class_weights(payload, args)  # trained before checkpoints recorded them
    args.dataset, args.split = None, "test"
    results = {name: evaluate(model, records) for name, records in _split_records(args).items()}
    print(_score_table(results, model.scheme))
    commit = _commit()
    provenance = {
        "version": Path(args.out).stem,
        "commit": commit,
        "reproduce": args.reproduce,
        "split": {"seed": args.seed, "rule": "facade3d.segment.datasets.load_split"},
        "epochs": payload["training"]["settings"]["epochs"],
        "selected_epoch": payload["training"]["selected_epoch"],
        "test_scores": {
            name: {k: r[k] for k in ("images", "pixel_accuracy", "mean_iou", "iou", "ignored_pixels")} for name, r in results.items()
        },
    }
    summary = ship_checkpoint(args.weights, KIND, args.out, provenance, model.config())
    print(f"{args.out}: {summary['file_bytes'] / 1e6:.1f} MB, weights sha256 {summary['sha256'][:12]}..., provenance {args.out}.json")
    return 0


def _relief_scores(args: argparse.Namespace, model) -> dict:
    """Scores of a relief model on each source's views of the relief set's ``args.part``, printed as a table."""
    from .depth.relief import score_by_source

    results = score_by_source(model, args.relief_set, args.part)
    lines = [
        "| views | n | recess RMSE (flat wall) | recess MAE (flat wall) | off-wall RMSE (flat wall) | all RMSE (flat wall) |",
        "|---|---|---|---|---|---|",
    ]
    for source, r in results.items():
        cells = [
            f"{r[f'{k}_{region}']:.3f} m ({r[f'{k}_{region}_zero']:.3f})"
            for k, region in (("rmse", "recess"), ("mae", "recess"), ("rmse", "off_wall"), ("rmse", "all"))
        ]
        lines.append(f"| {source} | {r['views']} | " + " | ".join(cells) + " |")
    print("\n".join(lines))
    return results


def _eval_depth(args: argparse.Namespace) -> int:
    from .depth.network import load_fcrn

    results = _relief_scores(args, load_fcrn(args.weights, relief=True)[0])
    if args.json:
        from .exchange import write_json

        write_json(args.json, results)
    return 0


def _ship_depth(args: argparse.Namespace) -> int:

    from .checkpoint import ship_checkpoint
    from .depth.network import KIND, load_fcrn

    model, payload = load_fcrn(args.weights, relief=True)
    results = _relief_scores(args, model)
    commit = _commit()
    provenance = {
        "version": Path(args.out).stem,
        "commit": commit,
        "reproduce": args.reproduce,
        "epochs": payload["training"]["settings"]["epochs"],
        "test_scores": results,
        "test_part": args.part,
    }
    summary = ship_checkpoint(args.weights, KIND, args.out, provenance)
    print(f"{args.out}: {summary['file_bytes'] / 1e6:.1f} MB, weights sha256 {summary['sha256'][:12]}..., provenance {args.out}.json")
    return 0


def _compare_runs(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from .deviation.summary import comparison_markdown
    from .exchange import write_text

    results = {}
    for entry in args.runs:
        name, _, folder = entry.partition("=")
        if not folder:
            raise ValueError(f"{entry!r}: give NAME=RESULTS_DIR")
        records = sorted(Path(folder).glob("*/deviation.json"))
        if not records:
            raise InputError(folder, "no */deviation.json in it (a results folder after the evaluate rule)")
        results[name] = {p.parent.name: json.loads(p.read_text())["model"][args.measure] for p in records}
    text = f"# Configurations side by side: model deviation {args.measure} (metres)\n\n" + comparison_markdown(
        results, tuple(args.statistics)
    )
    print(text)
    if args.out:
        write_text(args.out, text)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="facade3d", description="facade3d steps outside a campaign")
    commands = parser.add_subparsers(dest="command", required=True)
    depth = commands.add_parser("depth", help="single-image depth (FCRN) of photos")
    depth.add_argument("images", nargs="+", help="photos (ideally rectified facades)")
    depth.add_argument("--weights", required=True, help="FCRN checkpoint (facade3d format; depth or relief)")
    depth.add_argument(
        "--facade-size", type=float, nargs=2, metavar=("WIDTH_M", "HEIGHT_M"), help="the rectified façade's size (relief models)"
    )
    depth.add_argument(
        "--camera",
        type=float,
        nargs=3,
        metavar=("S_M", "T_M", "D_M"),
        help="where the photo was taken: metres from the façade's left edge, up from its bottom edge, out from the wall "
        "(relief models that read view slopes)",
    )
    depth.add_argument("--out", default="depth", help="output folder; one subfolder per photo (default: depth)")
    depth.add_argument("--size", type=int, nargs=2, metavar=("HEIGHT", "WIDTH"), help="output size (default: the photo's)")
    depth.add_argument("--device", default="auto", help="torch device (default: the GPU when torch sees one)")
    depth.set_defaults(run=_depth)
    check = commands.add_parser("check-inputs", help="check a sample sheet and every file it names")
    check.add_argument("--samples", default="config/samples.tsv")
    check.add_argument("--crs", default="EPSG:2100")
    check.add_argument(
        "--method",
        choices=("resection", "similarity"),
        default="resection",
        help="registration.method: how many control points each photo needs",
    )
    check.set_defaults(run=_check_inputs)
    segment = commands.add_parser("segment", help="facade segmentation (Pix2Pix / U-Net) of photos")
    segment.add_argument("images", nargs="+", help="photos (ideally rectified facades)")
    segment.add_argument(
        "--weights", default=str(SHIPPED_SEGMENTATION), help=f"segmentation checkpoint (default: the shipped {SHIPPED_SEGMENTATION.name})"
    )
    segment.add_argument(
        "--out",
        default="segment",
        help="output folder (default: segment): <stem>_labels.png (256x256 class indices), "
        "<stem>_labels_rgb.png (palette), <stem>_labels_full[_rgb].png (the photo's size)",
    )
    segment.add_argument("--reference", action="store_true", help="also accept a reference pix2pix latest_net_G.pth (unet_256, batch norm)")
    segment.add_argument("--scheme", default="etrims", help="palette a --reference generator paints (default: etrims)")
    segment.add_argument("--device", default="auto", help="torch device (default: the GPU when torch sees one)")
    segment.add_argument("--no-mirror", action="store_true", help=NO_MIRROR_HELP)
    segment.set_defaults(run=_segment)
    train = commands.add_parser("train-segmentation", help="train a segmentation network on labelled facades")
    train.add_argument(
        "--data",
        nargs=2,
        action="append",
        required=True,
        metavar=("LAYOUT", "DIR"),
        help="a dataset: layout cmp, labelmefacade, ruemonge or synthetic, and its folder (repeatable); train and val parts are used",
    )
    train.add_argument(
        "--repeat", nargs=2, action="append", metavar=("LAYOUT", "N"), help="each epoch sees LAYOUT's training images N times (repeatable)"
    )
    train.add_argument(
        "--partial-label",
        nargs=3,
        action="append",
        metavar=("LAYOUT", "CLASS", "CLASSES"),
        help="in LAYOUT's training part, CLASS stands for any of the comma-separated CLASSES (labels that leave things out; repeatable)",
    )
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
    train.add_argument("--compile", action="store_true", help="train through torch.compile (compiles for a minute or two first)")
    train.add_argument("--device", default="auto")
    train.set_defaults(run=_train_segmentation)
    evaluate = commands.add_parser(
        "eval-segmentation", help="per-class IoU of a segmentation network on a dataset's split, or on every test split"
    )
    evaluate.add_argument(
        "--weights", default=str(SHIPPED_SEGMENTATION), help=f"checkpoint (default: the shipped {SHIPPED_SEGMENTATION.name})"
    )
    evaluate.add_argument("--dataset", help="one dataset folder (with --layout); without it every test split under --data-root")
    evaluate.add_argument("--layout", choices=list(LAYOUTS))
    evaluate.add_argument(
        "--data-root", default="../shared/data", help="folder of the real datasets (docs/data.md; default ../shared/data)"
    )
    evaluate.add_argument(
        "--synthetic",
        action="append",
        metavar="LAYOUT=DIR",
        help="also a synthetic training set's test part, e.g. synthetic=results/training/synthetic (repeatable)",
    )
    evaluate.add_argument(
        "--split", default="test", choices=["train", "val", "test"], help="part of the fixed split of --dataset (default: test)"
    )
    evaluate.add_argument("--seed", type=int, default=2100, help="split seed (as in training)")
    evaluate.add_argument("--max-images", type=int, help="first N images of each split only")
    evaluate.add_argument("--json", help="also write the scores (per-class IoU, confusion matrix) here")
    evaluate.add_argument("--no-mirror", action="store_true", help=NO_MIRROR_HELP)
    evaluate.add_argument("--reference", action="store_true", help="also accept a reference pix2pix latest_net_G.pth")
    evaluate.add_argument("--scheme", default="etrims", help="palette a --reference generator paints")
    evaluate.add_argument("--device", default="auto")
    evaluate.set_defaults(run=_eval_segmentation)
    fetch = commands.add_parser("fetch-data", help="download the public labelled facade datasets into data_root, verified file by file")
    fetch.add_argument("--data-root", default="../shared/data", help="destination (config data_root; default ../shared/data)")
    fetch.add_argument("--dataset", nargs="+", help="which (default: all of the sources file)")
    fetch.add_argument(
        "--url", action="append", metavar="NAME=URL", help="another place to fetch a dataset's archive from (a mirror, file://...)"
    )
    fetch.add_argument("--sources", help="another sources file (default: resources/data/sources.yaml)")
    fetch.set_defaults(run=_fetch_data)
    ship = commands.add_parser(
        "ship-segmentation", help="score a trained segmentation checkpoint on every test split and write it as a shipped model"
    )
    ship.add_argument("--weights", required=True, help="the trained checkpoint (e.g. results/models/segmentation-real.pt)")
    ship.add_argument("--out", required=True, help="the shipped file (resources/models/segmentation-vN.pt) and its provenance (.json)")
    ship.add_argument("--data-root", default="../shared/data")
    ship.add_argument("--synthetic", action="append", metavar="LAYOUT=DIR", help="synthetic sets whose test parts are scored too")
    ship.add_argument("--seed", type=int, default=2100, help="split seed (as in training)")
    ship.add_argument(
        "--reproduce",
        default="snakemake train_segmentation --configfile config/train-real.yaml --cores 2",
        help="the command that trained it (recorded in the provenance)",
    )
    ship.set_defaults(run=_ship_segmentation)

    for name, run, help_text in (
        ("eval-depth", _eval_depth, "score a relief model on the relief set's views (per source, beside a flat wall)"),
        ("ship-depth", _ship_depth, "score a trained relief checkpoint on the relief set's test views and write it as a shipped model"),
    ):
        command = commands.add_parser(name, help=help_text)
        command.add_argument("--weights", required=True, help="relief checkpoint (e.g. results/models/depth-relief.pt)")
        command.add_argument("--relief-set", default="results/training/relief", help="relief set (rule relief_training_set)")
        command.add_argument("--part", default="test", choices=["train", "val", "test"])
        if name == "ship-depth":
            command.add_argument(
                "--out", required=True, help="the shipped file (resources/models/depth-relief-vN.pt) and its provenance (.json)"
            )
            command.add_argument(
                "--reproduce",
                default="snakemake train_depth --configfile config/train-relief.yaml --cores 2",
                help="the command that trains it (recorded)",
            )
        else:
            command.add_argument("--json", help="also write the scores here")
        command.set_defaults(run=run)
    compare = commands.add_parser(
        "compare-runs", help="deviation of several runs side by side (e.g. oracle vs network, Delaunay vs Poisson)"
    )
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
