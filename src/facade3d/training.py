"""What the networks' trainings share: the learning-rate schedule, the resumable state, compiling, bf16.

After every epoch a training saves its modules' and optimisers' states, the torch RNG, its
settings and its own record (epoch, history, ...) to ``<checkpoint>.partial``, atomically; a
run that finds the file continues from it, so a stopped training, resumed on this or another
machine, ends with the weights of an uninterrupted one. A partial made with other settings
is refused.
"""

from __future__ import annotations

import logging
import os
import shutil
from os import PathLike
from pathlib import Path

from .exchange import atomic_path

log = logging.getLogger(__name__)


class BestEpoch:
    """The weights of the best epoch so far by a validation score (``lower``: smaller is better).

    saved : ``{"epoch", "score", "model"}`` as a partial training stored it, or None. An epoch
    without a score (no validation data) is always taken: the last epoch is then the result.
    """

    def __init__(self, lower: bool, saved: dict | None = None) -> None:
        self.lower = lower
        self.saved = saved

    def offer(self, epoch: int, score: float | None, model) -> None:
        """Keep ``model``'s weights (a copy on the CPU) if ``score`` of ``epoch`` beats the best so far."""
        best = None if self.saved is None else self.saved["score"]
        if best is not None and score is not None and ((score >= best) if self.lower else (score <= best)):
            return
        self.saved = {"epoch": epoch, "score": score, "model": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}}

    @property
    def epoch(self) -> int:
        return self.saved["epoch"]

    @property
    def weights(self) -> dict:
        return self.saved["model"]

    def selected_by(self, score_name: str) -> str:
        """How the kept epoch was chosen: by ``score_name``, or as the last epoch when there were no scores."""
        return score_name if self.saved["score"] is not None else "last epoch"


def training_module(model, compile: bool):
    """The module a training step calls: ``model`` itself, or ``torch.compile(model)`` (Inductor's fused
    C++ kernels over the same parameters; the first steps, and each new batch shape, compile).
    Checkpoints, validation and inference keep using ``model``."""
    if not compile:
        return model
    compiler = cxx_compiler()
    if shutil.which(compiler) is None:
        raise RuntimeError(
            f"compile: true needs the C++ compiler {compiler!r} on PATH (or CXX naming one); install it or set compile: false"
        )
    import torch

    return torch.compile(model)


def weight_average(model, decay: float):
    """The exponential moving average of ``model``'s weights and BatchNorm statistics (Polyak
    averaging through torch's ``AveragedModel``), or None for ``decay`` 0.

    After each optimiser step ``update_parameters(model)`` moves every average by ``1 - decay``
    towards the network; ``.module`` is the averaged network a training validates and keeps.
    Over n steps per epoch, ``decay`` d averages about ``1 / (1 - d) / n`` epochs."""
    if not 0 <= decay < 1:
        raise ValueError(f"ema_decay must be in [0, 1), got {decay}")
    if decay == 0:
        return None
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

    return AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(decay), use_buffers=True)


#: How a training's forward passes compute: fp32, or bf16 (autocast: products and convolutions in bfloat16).
PRECISIONS = ("fp32", "bf16")


def native_bf16(device) -> bool:
    """Whether ``device`` computes bfloat16 in hardware (a GPU that supports it; a CPU with AVX512-BF16 or AMX)."""
    import torch

    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return device.type == "cpu" and (torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def forward_precision(precision: str, device):
    """The context a training step's forward pass runs in: ``torch.autocast`` to bfloat16 for
    ``bf16`` (matrix products and convolutions in bfloat16; the losses are computed in fp32 on its
    outputs), none for ``fp32``. bf16 on a device that would emulate it (10-25x slower) is refused."""
    import contextlib

    import torch

    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision == "fp32":
        return contextlib.nullcontext()
    if not native_bf16(device):
        raise ValueError(
            f"precision bf16 needs a device that computes bfloat16 in hardware (a CPU with AVX512-BF16 or AMX, "
            f"or a GPU); this {device.type} would emulate it 10-25x slower than fp32: use precision fp32"
        )
    return torch.autocast(device.type, dtype=torch.bfloat16)


def cxx_compiler() -> str:
    """The C++ compiler torch.compile's CPU backend (Inductor) builds its kernels with: ``$CXX``, else g++."""
    return os.environ.get("CXX", "g++")


def linear_decay(learning_rate: float, epochs: int, decay_share: float, epoch: int) -> float:
    """The reference pix2pix schedule: ``learning_rate``, then a linear fall towards 0 over the last
    ``decay_share`` of ``epochs`` (``epoch`` counted from 0)."""
    if not 0 <= decay_share <= 1:
        raise ValueError(f"decay_share must be in [0, 1], got {decay_share}")
    decay = round(epochs * decay_share)
    if decay == 0:
        return learning_rate
    return learning_rate * min(1.0, (epochs - epoch) / (decay + 1))


class PartialTraining:
    """The ``.partial`` file of a training towards ``checkpoint``.

    modules : name -> object with ``state_dict`` / ``load_state_dict`` (networks, optimisers)
    settings : the training's settings (a dict); a partial with others is refused
    """

    def __init__(self, checkpoint: str | PathLike[str], settings: dict, modules: dict) -> None:
        self.path = Path(str(checkpoint) + ".partial")
        self.settings = dict(settings)
        self.modules = modules

    def resume(self, device) -> dict | None:
        """The saved record (``epoch`` and what :meth:`save` was given) after loading every module's state
        and the torch RNG; None when there is no partial file."""
        import torch

        if not self.path.is_file():
            return None
        state = torch.load(self.path, map_location=device, weights_only=False)
        if state.get("settings") != self.settings:
            raise ValueError(f"{self.path} was made with other settings ({state.get('settings')}); delete it to start afresh")
        for name, module in self.modules.items():
            module.load_state_dict(state[name])
        torch.set_rng_state(state["torch_rng"])
        log.info("resuming from %s at epoch %d", self.path, state["epoch"])
        return {k: v for k, v in state.items() if k not in self.modules and k not in ("settings", "torch_rng")}

    def save(self, epoch: int, **record) -> None:
        """Save every module's state, the torch RNG and ``record`` after ``epoch`` (counted from 1)."""
        import torch

        state = {name: module.state_dict() for name, module in self.modules.items()}
        state.update(record, epoch=epoch, torch_rng=torch.get_rng_state(), settings=self.settings)
        with atomic_path(self.path) as tmp:
            torch.save(state, tmp)

    def finish(self) -> None:
        """Remove the partial file (the finished checkpoint is written)."""
        self.path.unlink(missing_ok=True)
