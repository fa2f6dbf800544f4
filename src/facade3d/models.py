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
    """``{role: {"path", "kind", "sha256", "architecture"[, "target"]}}`` of each checkpoint given; InputErrors
    listing every one that cannot be used."""
    from .classes import ETRIMS

    def open_segmentation(path):
        from .segment.network import load_segmenter

        return load_segmenter(path, {"scheme": ETRIMS.name}, reference=reference_segmentation)[1]

    def open_depth(path):
        from .depth.network import load_fcrn

        return load_fcrn(path)[1]

    found, problems = {}, []
    for role, path, open_payload in (("segmentation", segmentation, open_segmentation), ("depth", depth, open_depth)):
        if path is None:
            continue
        try:
            payload = open_payload(path)
        except InputError as error:
            problems.append(error)
            continue
        found[role] = {"path": str(path), "kind": payload["kind"], "sha256": payload["sha256"], "architecture": payload["architecture"]}
        if "target" in payload:
            found[role]["target"] = payload["target"]
    if problems:
        raise InputErrors(problems)
    return found
