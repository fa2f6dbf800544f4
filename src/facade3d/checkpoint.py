"""Network checkpoints: weights plus what made them, with a checksum.

A checkpoint is a ``torch.save`` dict::

    format        "facade3d-checkpoint/1"
    kind          "fcrn-depth", "pix2pix", ...
    architecture  the model's config() (must match on load)
    training      data, epochs, seed, ... (free-form, JSON-serialisable)
    state_dict    the weights
    sha256        checksum of the weights (names, shapes, dtypes and bytes, in key order)
    optimizer, epoch   present in resumable training checkpoints

A JSON sidecar (same name + ``.json``) repeats everything but the weights.
"""

from __future__ import annotations

import hashlib
import json
import os
from os import PathLike
from pathlib import Path

from .errors import InputError
from .exchange import atomic_path, sha256_file

FORMAT = "facade3d-checkpoint/1"
#: Where the workflow's own trained models live; weights configured anywhere else are brought by the user.
MODELS_DIR = "results/models"
#: The models the project ships (resources/models/ of the repository), each with its provenance beside it.
SHIPPED_MODELS = Path(__file__).resolve().parents[2] / "resources" / "models"
SHIPPED_SEGMENTATION = SHIPPED_MODELS / "segmentation-v2.pt"


def is_own_model(configured: str) -> bool:
    """Whether configured weights are the workflow's own (under ``MODELS_DIR``, trained by it), not brought."""
    return os.path.normpath(configured).startswith(MODELS_DIR + os.sep)


def training_output(configured: str, default_name: str, key: str) -> str:
    """The file a training rule writes: the configured weights when they are the workflow's own
    (under ``MODELS_DIR``), else ``MODELS_DIR/default_name``.

    A brought checkpoint is never a rule's output (Snakemake deletes a job's outputs before it
    runs, so a retraining would destroy it); it must exist, else InputError naming the config
    ``key`` and the path.
    """
    if is_own_model(configured):
        return os.path.normpath(configured)
    if not Path(configured).is_file():
        raise InputError(
            "config",
            f"{key}: the brought checkpoint {configured} does not exist (weights under {MODELS_DIR}/ are trained "
            "by the workflow; any other path must be a file you bring)",
        )
    return f"{MODELS_DIR}/{default_name}"


def weights_sha256(state_dict) -> str:
    """Checksum of a state dict: names, shapes, dtypes and raw bytes, in key order."""
    import torch

    digest = hashlib.sha256()
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu().contiguous()
        digest.update(name.encode())
        digest.update(str(tuple(tensor.shape)).encode())
        digest.update(str(tensor.dtype).encode())
        digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes() if tensor.numel() else b"")
    return digest.hexdigest()


def save_checkpoint(path: str | PathLike[str], kind: str, architecture: dict, state_dict, training: dict, **extra) -> str:
    """Write a checkpoint and its JSON sidecar atomically; returns the weights' checksum."""
    import torch

    checksum = weights_sha256(state_dict)
    payload = {
        "format": FORMAT,
        "kind": kind,
        "architecture": architecture,
        "training": training,
        "state_dict": state_dict,
        "sha256": checksum,
        **extra,
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    summary = {k: v for k, v in payload.items() if k not in ("state_dict", "optimizer")}
    with atomic_path(Path(str(path) + ".json")) as tmp:
        tmp.write_text(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")
    return checksum


def load_checkpoint(path: str | PathLike[str], kind: str, architecture: dict | None = None) -> dict:
    """Read and verify a checkpoint: InputError for a missing file, another kind, a checksum
    mismatch (a damaged file) or an architecture other than ``architecture`` (keys it gives must match)."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "weights file not found (train it with the workflow's training rule or give the path of yours)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for a damaged or foreign file
        raise InputError(path, f"not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise InputError(path, f"not a {FORMAT} file")
    if payload["kind"] != kind:
        raise InputError(path, f"holds a {payload['kind']!r} model, expected {kind!r}")
    checksum = weights_sha256(payload["state_dict"])
    if checksum != payload["sha256"]:
        raise InputError(
            path, f"checksum mismatch: weights hash to {checksum[:12]}..., the file records {payload['sha256'][:12]}... (damaged file)"
        )
    sidecar = Path(str(path) + ".json")
    if sidecar.is_file():
        try:
            provenance = json.loads(sidecar.read_text())
            recorded, recorded_file = provenance.get("sha256"), provenance.get("file_sha256")
        except (ValueError, AttributeError):
            raise InputError(sidecar, "the checkpoint's provenance is not a JSON object") from None
        if recorded is not None and recorded != checksum:
            raise InputError(
                path,
                f"the weights (sha256 {checksum[:12]}...) are not those its provenance {sidecar.name} describes "
                f"({str(recorded)[:12]}...): a file replaced or damaged",
            )
        if recorded_file is not None and recorded_file != sha256_file(path):
            raise InputError(path, f"the file's sha256 is not the {str(recorded_file)[:12]}... its provenance {sidecar.name} records")
    for key, value in (architecture or {}).items():
        stored = payload["architecture"].get(key)
        if stored != value and not (isinstance(stored, (list, tuple)) and list(stored) == list(value)):
            raise InputError(path, f"architecture mismatch: {key} is {stored!r} in the file, {value!r} in the configuration")
    return payload


def ship_checkpoint(
    source: str | PathLike[str], kind: str, target: str | PathLike[str], provenance: dict, architecture: dict | None = None
) -> dict:
    """A trained checkpoint as a shipped model: floating-point weights stored as float16 (loading casts
    them back), ``provenance`` (data, splits, scores, how to reproduce) added to its training record.

    ``architecture`` replaces the recorded one (the same network, with what its inference needs
    added). Writes ``target`` and its JSON sidecar atomically; returns the sidecar's content, which
    also holds ``file_sha256`` (of ``target``'s bytes) and ``file_bytes``.
    """

    payload = load_checkpoint(source, kind)
    state = {name: tensor.half() if tensor.is_floating_point() else tensor for name, tensor in payload["state_dict"].items()}
    training = {**payload["training"], "provenance": provenance, "shipped_from": {"file": str(source), "sha256": payload["sha256"]}}
    own = {"format", "kind", "architecture", "training", "state_dict", "sha256", "storage"}
    # what the network's loader reads besides (a depth model's target)
    extra = {key: value for key, value in payload.items() if key not in own}
    save_checkpoint(target, kind, architecture or payload["architecture"], state, training, storage="float16", **extra)
    sidecar = Path(str(target) + ".json")
    summary = json.loads(sidecar.read_text())
    summary.update(file_sha256=sha256_file(target), file_bytes=Path(target).stat().st_size)
    with atomic_path(sidecar) as tmp:
        tmp.write_text(json.dumps(summary, indent=2, sort_keys=True, default=str) + "\n")
    return summary


def pick_device(requested: str = "auto"):
    """``auto``: the GPU when torch sees one, else the CPU (a torch.device)."""
    import torch

    if requested == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(requested)
