"""Image and mask scores against exact counterfactuals (used by benchmarks/synthesis_quality.py)."""

from __future__ import annotations

import cv2
import numpy as np


def _ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM (Gaussian 11x11, sigma 1.5, as in Wang et al. 2004), averaged over channels."""
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2

    def blur(x):
        return cv2.GaussianBlur(x, (11, 11), 1.5)

    mu_a, mu_b = blur(a), blur(b)
    saa = blur(a * a) - mu_a**2
    sbb = blur(b * b) - mu_b**2
    sab = blur(a * b) - mu_a * mu_b
    m = ((2 * mu_a * mu_b + c1) * (2 * sab + c2)) / ((mu_a**2 + mu_b**2 + c1) * (saa + sbb + c2))
    return m.mean(axis=-1) if m.ndim == 3 else m


def region_scores(pred: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> dict[str, float | None]:
    """PSNR (dB) and SSIM of ``pred`` vs ``ref`` inside and outside ``mask``, pooled over all frames.

    ``pred``/``ref``: uint8 (T, H, W, 3); ``mask``: bool (T, H, W). A region with no pixels scores None;
    identical pixels give PSNR inf (reported as None in JSON by the caller if needed).
    """
    pred, ref, mask = np.asarray(pred), np.asarray(ref), np.asarray(mask, dtype=bool)
    sq = ((pred.astype(np.float64) - ref.astype(np.float64)) ** 2).mean(axis=-1)
    ssim = np.stack([_ssim_map(p, r) for p, r in zip(pred, ref, strict=True)])
    out: dict[str, float | None] = {}
    for name, region in (("inside", mask), ("outside", ~mask)):
        if not region.any():
            out[f"psnr_{name}"] = out[f"ssim_{name}"] = None
            continue
        mse = float(sq[region].mean())
        out[f"psnr_{name}"] = float("inf") if mse == 0 else float(10 * np.log10(255.0**2 / mse))
        out[f"ssim_{name}"] = float(ssim[region].mean())
    return out


def mask_iou(pred: np.ndarray, ref: np.ndarray) -> float | None:
    """Intersection over union pooled over frames; None when both masks are empty."""
    pred, ref = np.asarray(pred, dtype=bool), np.asarray(ref, dtype=bool)
    union = np.logical_or(pred, ref).sum()
    return None if union == 0 else float(np.logical_and(pred, ref).sum() / union)
