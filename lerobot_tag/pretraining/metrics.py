"""Held-out accuracy of a per-patch grounding prediction, for naming the target and for naming a distractor.

For each row (an image and an instruction naming one of its objects) the model gives one logit per image
patch; the label is the set of patches the named object covers (any of its pixels, the rule of
:mod:`lerobot_tag.attention.share`).

- ``top_patch_hit``: the highest-logit patch is one the named object covers.
- ``iou``: the intersection over union of the patches with probability above 0.5 (logit > 0) and the covered ones.
- ``chance``: the named object's fraction of the patches. A patch drawn at random hits with that probability,
  and predicting every patch gives that IoU, so both metrics are read against it.

Rows naming the target and rows naming a distractor are reported apart: a model that does not read the text
gives the same map for both, so it can do well on one group only by doing badly on the other (if it finds
the target, it hits a distractor only where the two share a patch). ``top_patch_on_target`` (distractor rows)
is how often the top patch falls on the scene's target and not on the named distractor: that confusion.
"""

from __future__ import annotations

import torch
from torch import Tensor

GROUPS = ("target", "distractor")


def row_scores(logits: Tensor, covered: Tensor) -> dict[str, Tensor]:
    """(N, P) logits and (N, P) bool labels -> per-row ``hit``, ``iou`` and ``chance`` (N,)."""
    if logits.shape != covered.shape or logits.ndim != 2:
        raise ValueError(f"logits {tuple(logits.shape)} and labels {tuple(covered.shape)} must both be (rows, patches)")
    if not covered.any(dim=1).all():
        raise ValueError("every row's named object must cover at least one patch")
    top = logits.argmax(dim=1)
    rows = torch.arange(len(logits))
    pred = logits > 0
    union = (pred | covered).sum(dim=1)
    return {
        "hit": covered[rows, top].float(),
        "iou": (pred & covered).sum(dim=1) / union,
        "chance": covered.float().mean(dim=1),
        "top": top,
    }


def grounding_metrics(
    logits: Tensor, covered: Tensor, names_target: Tensor, target_covered: Tensor | None = None
) -> dict[str, dict[str, float]]:
    """The metrics of the module docstring per group (``target``, ``distractor``) and over ``all`` rows.

    ``names_target`` (N,) bool: the row names its scene's target. ``target_covered`` (N, P) bool, optional: the
    scene's target patches, for ``top_patch_on_target`` of the distractor rows."""
    scores = row_scores(logits, covered)
    names_target = names_target.bool()
    out = {}
    for group, sel in (("target", names_target), ("distractor", ~names_target), ("all", torch.ones_like(names_target))):
        n = int(sel.sum())
        stats = {"rows": n}
        for key, name in (("hit", "top_patch_hit"), ("iou", "iou"), ("chance", "chance")):
            stats[name] = float(scores[key][sel].mean()) if n else float("nan")
        if group == "distractor" and target_covered is not None:
            rows = torch.arange(len(logits))
            on_target = target_covered[rows, scores["top"]] & ~covered[rows, scores["top"]]
            stats["top_patch_on_target"] = float(on_target[sel].float().mean()) if n else float("nan")
        out[group] = stats
    return out
