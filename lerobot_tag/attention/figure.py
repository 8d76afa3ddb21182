"""Paper-style attention figures: the camera image, the uncond image and the action tokens' attention
over the camera's patches, each map drawn over the image it was computed on, target outlined.

Each map is drawn as a distribution over the camera's patches, the maps of one row on one colour
scale; the panel titles give the target's share and the most attended distractor's.
matplotlib is imported only here (the ``experiment`` extra), with the Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..reporting.figures import save_figure

TARGET_COLOR, DISTRACTOR_COLOR = "lime", "white"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_image(
    ax,
    image: np.ndarray,
    title: str,
    target_mask: np.ndarray | None = None,
    distractor_masks: list[np.ndarray] | None = None,
) -> None:
    ax.imshow(image, interpolation="nearest")
    for mask, color, style in ([(target_mask, TARGET_COLOR, "solid")] if target_mask is not None else []) + [
        (m, DISTRACTOR_COLOR, "dashed") for m in distractor_masks or []
    ]:
        if mask.any():
            ax.contour(mask.astype(float), levels=[0.5], colors=color, linewidths=0.8, linestyles=style)
    ax.set_title(title, fontsize=8)
    ax.set_axis_off()


def _normalized(patch_map) -> np.ndarray:
    """A map as a distribution over the camera's patches (what the shares are computed from)."""
    m = np.asarray(patch_map, dtype=float)
    return m / max(m.sum(), 1e-12)


def draw_heatmap(
    ax,
    image: np.ndarray,
    patch_map: np.ndarray,
    grid: tuple[int, int],
    title: str,
    target_mask: np.ndarray | None = None,
    vmax: float | None = None,
) -> None:
    """``patch_map`` (patches,) row-major over ``grid``, over ``image`` (H, W, 3), as a distribution over
    the patches; ``vmax`` (default: its own maximum) lets the maps of one figure row share a scale."""
    h, w = image.shape[:2]
    m = _normalized(patch_map).reshape(grid)
    ax.imshow(image, interpolation="nearest")
    ax.imshow(
        m,
        cmap="jet",
        alpha=0.5,
        vmin=0,
        vmax=vmax or m.max(),
        interpolation="nearest",
        extent=(-0.5, w - 0.5, h - 0.5, -0.5),
    )
    if target_mask is not None and target_mask.any():
        ax.contour(target_mask.astype(float), levels=[0.5], colors=TARGET_COLOR, linewidths=0.8)
    ax.set_title(title, fontsize=8)
    ax.set_axis_off()


def share_title(label: str, summary: dict) -> str:
    s = summary["all"]
    top = s["top_distractor"]
    return f"{label}\ntarget {s['target']:.2f}" + ("" if top is None else f", top distractor {top:.2f}")


def scene_row(axes, result: dict, images: dict, uncond_label: str = "uncond") -> None:
    """One scene across five axes: camera, uncond image, plain, cond and uncond attention."""
    grid = tuple(result["grid"])
    target = images["target_mask"]
    label = result.get("label") or f"{result['setting']} seed {result['reset_seed']}"
    draw_image(axes[0], images["image"], f"{label}\n{result['instruction']}", target, list(images["distractor_masks"]))
    draw_image(axes[1], images["uncond_image"], f"uncond image\n({uncond_label})")
    branches = [b for b in ("plain", "cond", "uncond") if result.get(b)]
    vmax = max(_normalized(result[b]["map"]).max() for b in branches)  # one scale per row
    w = result["guidance_scale"]
    draw_heatmap(
        axes[2], images["image"], result["plain"]["map"], grid, share_title("w = 1", result["plain"]), target, vmax
    )
    draw_heatmap(
        axes[3],
        images["image"],
        result["cond"]["map"],
        grid,
        share_title(f"w = {w:g}, cond", result["cond"]),
        target,
        vmax,
    )
    if result.get("uncond"):
        draw_heatmap(
            axes[4],
            images["uncond_image"],
            result["uncond"]["map"],
            grid,
            share_title(f"w = {w:g}, uncond", result["uncond"]),
            target,
            vmax,
        )
    else:
        axes[4].set_axis_off()


def scenes_figure(rows: list[tuple[dict, dict]], path: Path, title: str = "", uncond_label: str = "uncond") -> Path:
    """A figure of scenes, one row each: ``rows`` of (analysis result, images) pairs."""
    plt = _plt()
    fig, axes = plt.subplots(len(rows), 5, figsize=(10.0, 2.2 * len(rows)), squeeze=False)
    for ax_row, (result, images) in zip(axes, rows, strict=True):
        scene_row(ax_row, result, images, uncond_label)
    if title:
        fig.suptitle(title, fontsize=9)
    save_figure(fig, path, dpi=130)
    return path


def demo_figure(
    result: dict, images: dict, trajectories: dict[str, np.ndarray], path: Path, uncond_label: str = "background"
) -> Path:
    """The demo's figure: camera, uncond image, cond and uncond attention of the first observation, and
    the end effector's image-plane path of one episode per guidance scale drawn over the camera image."""
    plt = _plt()
    fig, axes = plt.subplots(1, 5, figsize=(11.0, 2.7))
    grid = tuple(result["grid"])
    target = images["target_mask"]
    w = result["guidance_scale"]
    draw_image(
        axes[0],
        images["image"],
        f"camera (seed {result['reset_seed']})\n{result['instruction']}",
        target,
        list(images["distractor_masks"]),
    )
    draw_image(axes[1], images["uncond_image"], f"uncond image\n({uncond_label})")
    vmax = max(_normalized(result[b]["map"]).max() for b in ("cond", "uncond"))
    draw_heatmap(
        axes[2],
        images["image"],
        result["cond"]["map"],
        grid,
        share_title(f"cond attention, w = {w:g}", result["cond"]),
        target,
        vmax,
    )
    draw_heatmap(
        axes[3],
        images["uncond_image"],
        result["uncond"]["map"],
        grid,
        share_title("uncond attention", result["uncond"]),
        target,
        vmax,
    )
    draw_image(axes[4], images["image"], "end-effector path", target)
    h, wd = images["image"].shape[:2]
    # The first path wide and solid, the next ones narrow and dashed on top: identical paths stay visible.
    styles = (("tab:orange", "-", 2.6), ("tab:cyan", "--", 1.3), ("tab:pink", ":", 1.3))
    for (label, uv), (color, ls, lw) in zip(trajectories.items(), styles, strict=False):
        uv = np.asarray(uv) - 0.5  # pixel centres sit at integer coordinates in imshow
        axes[4].plot(uv[:, 0], uv[:, 1], ls, color=color, lw=lw, label=label)
        axes[4].plot(uv[-1, 0], uv[-1, 1], "o", color=color, ms=2 + lw)
    axes[4].set_xlim(-0.5, wd - 0.5)
    axes[4].set_ylim(h - 0.5, -0.5)
    axes[4].legend(fontsize=6, loc="lower left", framealpha=0.7)
    save_figure(fig, path, dpi=130)
    return path
