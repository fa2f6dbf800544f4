"""The networks a campaign runs: brought weights checked once, before any façade job.

A checkpoint the user brings (any configured weights outside ``results/models/``) is opened
and verified by the same loader its stage uses (kind, checksum, provenance sidecar,
architecture), so a depth model given as segmentation weights, a truncated file or a
replaced one stops the run with its name before the first façade starts.
"""

from __future__ import annotations

from os import PathLike

from .errors import InputError, InputErrors


def check_brought_weights(
    segmentation: str | PathLike[str] | None = None, depth: str | PathLike[str] | None = None, reference_segmentation: bool = False
) -> dict:
    """``{role: {"path", "kind", "sha256", "architecture"}}`` of each checkpoint given; InputErrors
    listing every one that cannot be used."""
    from .classes import ETRIMS

    found, problems = {}, []
    if segmentation is not None:
        from .segment.network import load_segmenter

        try:
            _, payload = load_segmenter(segmentation, {"scheme": ETRIMS.name}, reference=reference_segmentation)
            found["segmentation"] = _describe(segmentation, payload)
        except InputError as error:
            problems.append(error)
    if depth is not None:
        from .depth.network import load_fcrn

        try:
            _, payload = load_fcrn(depth)
            found["depth"] = _describe(depth, payload)
        except InputError as error:
            problems.append(error)
    if problems:
        raise InputErrors(problems)
    return found


def _describe(path, payload: dict) -> dict:
    return {"path": str(path), "kind": payload["kind"], "sha256": payload["sha256"], "architecture": payload["architecture"]}
