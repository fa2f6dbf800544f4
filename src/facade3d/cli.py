"""The ``facade3d`` command: the library's steps outside a campaign.

    facade3d depth IMAGE... --weights W [--out DIR] [--size H W]
    facade3d check-inputs [--samples config/samples.tsv] [--crs EPSG:2100]
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .errors import InputError, InputErrors


def _depth(args: argparse.Namespace) -> int:
    from .depth.facade import preview
    from .depth.network import NETWORK_SIZES, load_fcrn, pick_device, predict_depth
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
    check_campaign(sheet, args.samples, args.crs)
    print(f"{args.samples}: {len(sheet)} facade(s), inputs ok")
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
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.run(args)
    except (InputError, InputErrors, ValueError) as exc:
        print(f"facade3d {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
