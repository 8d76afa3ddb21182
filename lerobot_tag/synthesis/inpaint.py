"""Stage 4: inpainting backends, chosen by name (``--inpaint.backend``).

- ``telea`` / ``ns``: OpenCV's ``cv2.inpaint`` (Telea's fast marching / Navier-Stokes), frame by
  frame. No weights, always available; the default.
- ``gray_mask`` / ``black_mask``: no inpainting, the mask is filled with a constant (the paper's
  real-time masking ablations). They reuse the same masks as the erasing backends.
- ``minimax_remover``: the paper's learned video inpainter. It has no license, so this project never
  ships or downloads it; it is used only when the user installed it themselves.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable

import cv2
import numpy as np

from . import masks as mask_ops

_OPENCV_FLAGS = {"telea": cv2.INPAINT_TELEA, "ns": cv2.INPAINT_NS}


class OpenCVInpainter:
    """``cv2.inpaint`` per frame; ``method`` is ``telea`` or ``ns``."""

    def __init__(self, method: str = "telea", radius: int = 3):
        if method not in _OPENCV_FLAGS:
            raise ValueError(f"OpenCV inpainting method must be one of {sorted(_OPENCV_FLAGS)}, got {method!r}")
        self.name = method
        self.flag = _OPENCV_FLAGS[method]
        self.radius = radius

    def inpaint(self, frames: np.ndarray, masks: np.ndarray) -> np.ndarray:
        frames = np.asarray(frames, dtype=np.uint8)
        masks = np.asarray(masks, dtype=bool)
        out = frames.copy()
        for i in range(len(frames)):
            if masks[i].any():
                out[i] = cv2.inpaint(frames[i], masks[i].astype(np.uint8) * 255, self.radius, self.flag)
        return out


class MaskFillInpainter:
    """Fills the mask with one value: gray (128) or black (0)."""

    def __init__(self, name: str, value: int):
        self.name = name
        self.value = value

    def inpaint(self, frames: np.ndarray, masks: np.ndarray) -> np.ndarray:
        return mask_ops.fill(frames, masks, self.value)


MINIMAX_INSTALL_HINT = (
    "MiniMax-Remover is not installed. It has no license, so lerobot-tag cannot ship or download it. "
    "To use it, clone https://github.com/zibojia/MiniMax-Remover yourself, put the clone on PYTHONPATH "
    "(it provides the modules 'pipeline_minimax_remover' and 'transformer_minimax_remover'), download its "
    "weights (vae/, transformer/, scheduler/) and pass --inpaint.minimax_weights=/path/to/weights. "
    "Otherwise use --inpaint.backend=telea (default) or ns."
)


def minimax_remover_available() -> bool:
    return all(
        importlib.util.find_spec(m) is not None for m in ("pipeline_minimax_remover", "transformer_minimax_remover")
    )


class MiniMaxRemoverInpainter:
    """Adapter for a user-installed MiniMax-Remover (diffusers ``AutoencoderKLWan`` + its transformer).

    Frames are scaled to ``height`` x ``width`` (the paper's fixed resolution), run through the
    video pipeline for ``steps`` denoising steps, and scaled back. The upstream code targets CUDA
    and fp16.
    """

    def __init__(
        self,
        weights: str,
        device: str = "cuda",
        height: int = 480,
        width: int = 832,
        steps: int = 10,
        iterations: int = 6,
        seed: int = 0,
    ):
        if not minimax_remover_available():
            raise ImportError(MINIMAX_INSTALL_HINT)
        if not weights:
            raise ValueError(
                "--inpaint.minimax_weights is required for the minimax_remover backend. " + MINIMAX_INSTALL_HINT
            )
        import torch
        from diffusers.models import AutoencoderKLWan
        from diffusers.schedulers import UniPCMultistepScheduler

        pipeline_mod = importlib.import_module("pipeline_minimax_remover")
        transformer_mod = importlib.import_module("transformer_minimax_remover")
        dtype = torch.float16 if device.startswith("cuda") else torch.float32
        vae = AutoencoderKLWan.from_pretrained(f"{weights}/vae", torch_dtype=dtype)
        transformer = transformer_mod.Transformer3DModel.from_pretrained(f"{weights}/transformer", torch_dtype=dtype)
        scheduler = UniPCMultistepScheduler.from_pretrained(f"{weights}/scheduler")
        self.pipe = pipeline_mod.Minimax_Remover_Pipeline(vae=vae, transformer=transformer, scheduler=scheduler).to(
            device
        )
        self.name = "minimax_remover"
        self.device, self.height, self.width = device, height, width
        self.steps, self.iterations, self.seed = steps, iterations, seed

    def inpaint(self, frames: np.ndarray, masks: np.ndarray) -> np.ndarray:
        import torch

        t, h, w = np.asarray(frames).shape[:3]
        imgs = np.stack([cv2.resize(f, (self.width, self.height), interpolation=cv2.INTER_AREA) for f in frames])
        ms = np.stack(
            [cv2.resize(m.astype(np.uint8), (self.width, self.height), interpolation=cv2.INTER_NEAREST) for m in masks]
        )
        images = torch.from_numpy(imgs).float() / 127.5 - 1.0
        mask_t = torch.from_numpy(ms).float()[..., None]
        result = self.pipe(
            images=images,
            masks=mask_t,
            num_frames=t,
            height=self.height,
            width=self.width,
            num_inference_steps=self.steps,
            generator=torch.Generator(device=self.device).manual_seed(self.seed),
            iterations=self.iterations,
        ).frames[0]
        out = np.stack([cv2.resize(np.asarray(f), (w, h), interpolation=cv2.INTER_AREA) for f in result])
        if out.dtype != np.uint8:
            out = np.clip(out * 255.0 if out.max() <= 1.0 else out, 0, 255).round().astype(np.uint8)
        # Outside the mask the source pixels are kept exactly; the model only decides the masked region.
        keep = ~np.asarray(masks, dtype=bool)
        out[keep] = np.asarray(frames)[keep]
        return out


_BACKENDS: dict[str, Callable[..., object]] = {
    "telea": lambda **kw: OpenCVInpainter("telea", radius=kw.get("radius", 3)),
    "ns": lambda **kw: OpenCVInpainter("ns", radius=kw.get("radius", 3)),
    "gray_mask": lambda **kw: MaskFillInpainter("gray_mask", mask_ops.GRAY),
    "black_mask": lambda **kw: MaskFillInpainter("black_mask", 0),
    "minimax_remover": lambda **kw: MiniMaxRemoverInpainter(
        weights=kw.get("minimax_weights", ""), device=kw.get("device", "cuda")
    ),
}

ERASING_BACKENDS = ("telea", "ns", "minimax_remover")
MASK_ONLY_BACKENDS = ("gray_mask", "black_mask")


def register_inpainter(name: str, factory: Callable[..., object]) -> None:
    """Add a backend selectable with ``--inpaint.backend=<name>`` (``factory(**options)`` -> Inpainter)."""
    _BACKENDS[name] = factory


def available_backends() -> list[str]:
    return sorted(_BACKENDS)


def make_inpainter(name: str, **options) -> object:
    if name not in _BACKENDS:
        raise ValueError(f"unknown inpainting backend {name!r}; choose one of {available_backends()}")
    return _BACKENDS[name](**options)
