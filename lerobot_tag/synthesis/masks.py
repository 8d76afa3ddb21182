"""Mask helpers shared by the tracker, the inpainters and the dataset writer.

Inside the pipeline a mask is a boolean array (T, H, W) or (H, W). On disk (LeRobot streams) it is
uint8 HxWx3 with values 0/255 and three identical channels, so that LeRobot's image and video
paths accept it (see ``lerobot_tag.naming``).
"""

from __future__ import annotations

import cv2
import numpy as np

GRAY = 128


def dilate(masks: np.ndarray, kernel_size: int = 5) -> np.ndarray:
    """Dilate boolean masks with a square ``kernel_size`` kernel (the paper uses 5x5).

    Dilation makes the inpainted region cover the object's boundary pixels, which the tracker often
    misses by one or two pixels and which would otherwise leave a visible outline.
    """
    if kernel_size < 1:
        raise ValueError(f"dilation kernel_size must be >= 1, got {kernel_size}")
    masks = np.asarray(masks, dtype=bool)
    if kernel_size == 1:
        return masks.copy()
    kernel = np.ones((kernel_size, kernel_size), np.uint8)
    flat = masks.reshape(-1, *masks.shape[-2:]).astype(np.uint8)
    out = np.stack([cv2.dilate(m, kernel, iterations=1) for m in flat]).astype(bool)
    return out.reshape(masks.shape)


def boxes_to_masks(boxes: np.ndarray, height: int, width: int) -> np.ndarray:
    """Filled rectangles, one boolean (H, W) mask per xyxy box (clipped to the frame)."""
    out = np.zeros((len(boxes), height, width), dtype=bool)
    for i, (x0, y0, x1, y1) in enumerate(np.asarray(boxes, dtype=float)):
        xa, ya = max(int(np.floor(x0)), 0), max(int(np.floor(y0)), 0)
        xb, yb = min(int(np.ceil(x1)), width), min(int(np.ceil(y1)), height)
        out[i, ya:yb, xa:xb] = True
    return out


def to_mask_image(mask: np.ndarray) -> np.ndarray:
    """Boolean (H, W) -> uint8 (H, W, 3) with 0/255, the on-disk form of ``_target_mask``."""
    m = np.asarray(mask, dtype=bool)
    return np.repeat((m.astype(np.uint8) * 255)[..., None], 3, axis=-1)


def from_mask_image(image: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """uint8 0/255 or float [0, 1] mask image (HWC or CHW, any channel count) -> boolean (H, W)."""
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[0] in (1, 3) and a.shape[-1] not in (1, 3):
        a = np.moveaxis(a, 0, -1)
    if a.ndim == 3:
        a = a.max(axis=-1)
    scale = 255.0 if a.dtype == np.uint8 else 1.0
    return a.astype(np.float32) / scale > threshold


def area_fraction(mask: np.ndarray) -> float:
    """Fraction of pixels inside the mask (over all frames for a video)."""
    m = np.asarray(mask, dtype=bool)
    return float(m.mean()) if m.size else 0.0


def fill(frames: np.ndarray, masks: np.ndarray, value: int) -> np.ndarray:
    """Frames with the masked pixels set to a constant (the ``gray_mask`` / ``black_mask`` modes)."""
    out = np.array(frames, dtype=np.uint8, copy=True)
    out[np.asarray(masks, dtype=bool)] = value
    return out
