"""One grounding pretraining: scenes -> the VLM trained on the grounding task -> a base checkpoint.

The run keeps its state (the policy's and the head's weights, the optimiser, the step, the loss and held-out
history) in ``<work_dir>/state.pt`` every ``save_freq`` steps, written whole, and a rerun continues from it.
Each step's rows are drawn from a generator seeded by the step alone and nothing else draws random numbers,
so a resumed run computes what an uninterrupted one does. Only the VLM and the head are optimised; the
action expert and the policy's other layers keep the values LeRobot's constructor gave them.

The base is the whole policy (the head dropped) saved by ``save_pretrained`` with the type's pre- and
post-processors (as the convert modules write them), and ``pretraining.json`` beside them: data seeds, steps,
held-out accuracy, the sha256 of ``model.safetensors`` and the software. It is written to a sibling folder
and renamed into place, so ``base_dir`` is either absent or complete; a base whose record has this recipe's
fingerprint is finished, and a rerun returns its record without training.
"""

from __future__ import annotations

import io
import json
import logging
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..atomic import write_atomic
from ..reporting import provenance
from .config import PretrainSpec
from .grounding import (
    GroundingHead,
    build_policy,
    grounding_logits,
    patch_grid,
    patch_labels,
    raw_rows,
    vlm_module,
    vlm_width,
)
from .metrics import grounding_metrics
from .scenes import SceneSet, load_scenes

RECORD = "pretraining.json"  # beside the base's model.safetensors
STATE = "state.pt"  # the pretraining's own checkpoint, in work_dir
EVAL_BATCH = 64
GRAD_CLIP = 1.0
logger = logging.getLogger(__name__)


def finished_record(base_dir: Path, fingerprint: str | None = None) -> dict | None:
    """The record of a complete base at ``base_dir`` (with this fingerprint, if given), else None. A complete base
    of another recipe is an error: it is never overwritten silently."""
    record_path, weights = Path(base_dir) / RECORD, Path(base_dir) / "model.safetensors"
    if not (record_path.is_file() and weights.is_file()):
        return None
    record = json.loads(record_path.read_text())
    if fingerprint is not None and record.get("fingerprint") != fingerprint:
        raise ValueError(
            f"{base_dir} holds a base pretrained with another recipe (fingerprint {record.get('fingerprint')}, "
            f"this one {fingerprint}); delete it, or point base_checkpoint elsewhere."
        )
    if provenance.sha256_file(weights) != record["model_sha256"]:
        raise ValueError(f"{weights} is not the file its {RECORD} describes (sha256 differs); delete {base_dir}.")
    return record


def state_stats(scenes: SceneSet) -> dict[str, dict[str, torch.Tensor]]:
    """The normalization stats of the scenes' states (LeRobot's own statistics), for the processors."""
    from lerobot.datasets.compute_stats import get_feature_stats

    stats = get_feature_stats(scenes.state.astype(np.float64), axis=0, keepdims=False)
    return {"observation.state": {k: torch.as_tensor(v, dtype=torch.float32) for k, v in stats.items()}}


def learning_rate(spec: PretrainSpec, step: int) -> float:
    if step < spec.warmup_steps:
        return spec.lr * (step + 1) / spec.warmup_steps
    progress = (step - spec.warmup_steps) / max(1, spec.steps - spec.warmup_steps)
    return spec.lr * 0.5 * (1 + math.cos(math.pi * min(progress, 1.0)))


def step_rows(spec: PretrainSpec, step: int, usable: np.ndarray, visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step ``step``'s rows: ``batch_size / 2`` scenes, each twice in a row, naming its target then one of its
    visible distractors. Seeded by the step alone (and the run's init seed), so a resumed run draws the same."""
    rng = np.random.default_rng([spec.init_seed, step])
    scenes = rng.choice(usable, size=spec.batch_size // 2, replace=False)
    distractors = np.array([rng.choice(np.flatnonzero(visible[s, 1:])) + 1 for s in scenes])
    return np.repeat(scenes, 2), np.stack([np.zeros_like(distractors), distractors], axis=1).reshape(-1)


def held_out_rows(visible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every visible object of every held-out scene that has its target and a distractor in view."""
    scenes = np.flatnonzero(visible[:, 0] & visible[:, 1:].any(axis=1))
    rows = [(s, k) for s in scenes for k in np.flatnonzero(visible[s])]
    scene_index, object_index = (np.array(x, dtype=np.int64) for x in zip(*rows, strict=True))
    return scene_index, object_index


def visible_objects(labels: torch.Tensor) -> np.ndarray:
    """(N, MAX_OBJECTS) bool: the object covers at least one patch (absent and hidden objects do not)."""
    return labels.any(dim=-1).numpy()


@torch.no_grad()
def evaluate(policy, head, pre, scenes: SceneSet, labels: torch.Tensor, rows: tuple[np.ndarray, np.ndarray]) -> dict:
    """:func:`~.metrics.grounding_metrics` on the held-out rows."""
    policy.eval()
    scene_index, object_index = rows
    logits = []
    for i in range(0, len(scene_index), EVAL_BATCH):
        s, k = scene_index[i : i + EVAL_BATCH], object_index[i : i + EVAL_BATCH]
        logits.append(grounding_logits(policy, head, pre(raw_rows(scenes, s, k))))
    return grounding_metrics(
        torch.cat(logits),
        labels[scene_index, object_index],
        torch.from_numpy(object_index == 0),
        target_covered=labels[scene_index, 0],
    )


def _save_state(path: Path, payload: dict) -> None:
    buf = io.BytesIO()
    torch.save(payload, buf)
    write_atomic(path, buf.getvalue())


def pretrain(
    policy_type: str,
    spec: PretrainSpec,
    base_dir: Path,
    work_dir: Path,
    scenes_dir: Path,
    image_size: int = 64,
    reserved: dict[str, range] | None = None,
    on_step: Callable[[int], None] | None = None,
) -> dict:
    """Pretrain ``policy_type``'s tiny VLM on grounding and write the base at ``base_dir``; returns its record.

    ``reserved``: the seed ranges the scenes must avoid besides the floor (the experiment's recording and
    evaluation). ``on_step(step)`` is called after every finished step (tests interrupt a run with it)."""
    base_dir, work_dir = Path(base_dir), Path(work_dir)
    spec.check_disjoint(reserved or {})
    fingerprint = spec.fingerprint(policy_type, image_size)
    record = finished_record(base_dir, fingerprint)
    if record is not None:
        logger.info("%s: pretrained already (%s)", policy_type, base_dir)
        return record
    threads = torch.get_num_threads()
    torch.set_num_threads(spec.torch_threads)
    try:
        return _pretrain(policy_type, spec, base_dir, work_dir, Path(scenes_dir), image_size, fingerprint, on_step)
    finally:
        torch.set_num_threads(threads)


def _pretrain(policy_type, spec, base_dir, work_dir, scenes_dir, image_size, fingerprint, on_step) -> dict:
    from .. import registry

    train = load_scenes(scenes_dir, spec.settings, spec.seed, spec.scenes, image_size, "training scenes")
    held = load_scenes(
        scenes_dir, spec.settings, spec.held_out_seed, spec.held_out_scenes, image_size, "held-out scenes"
    )
    policy = build_policy(policy_type, image_size, spec.init_seed)
    torch.manual_seed(spec.init_seed + 1)
    head = GroundingHead(vlm_width(policy))
    stats = state_stats(train)
    pre, post = registry.get(policy_type).make_processors(policy.config, dataset_stats=stats)
    grid, _ = patch_grid(policy, pre(raw_rows(train, np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))))
    labels, held_labels = patch_labels(policy, train, grid), patch_labels(policy, held, grid)
    visible = visible_objects(labels)
    usable = np.flatnonzero(visible[:, 0] & visible[:, 1:].any(axis=1))
    if len(usable) < spec.batch_size // 2:
        raise ValueError(f"only {len(usable)} training scenes show their target and a distractor; add scenes")
    rows = held_out_rows(visible_objects(held_labels))

    vlm = vlm_module(policy)
    for p in vlm.parameters():  # LeRobot freezes tiny SmolVLA's last text layer and norm; the head reads them
        p.requires_grad_(True)
    params = [*vlm.parameters(), *head.parameters()]
    optimizer = torch.optim.AdamW(params, lr=spec.lr, betas=(0.9, 0.95), weight_decay=spec.weight_decay)
    history: dict = {"loss": [], "held_out": [], "seconds": 0.0}
    start = 0
    state_path = work_dir / STATE
    if state_path.is_file():
        state = torch.load(state_path, weights_only=False)
        if state["fingerprint"] != fingerprint:
            raise ValueError(
                f"{state_path} is a pretraining of another recipe; delete {work_dir} to start this one over."
            )
        policy.load_state_dict(state["policy"], strict=True)
        head.load_state_dict(state["head"])
        optimizer.load_state_dict(state["optimizer"])
        start, history = state["step"], state["history"]
        logger.info("%s: resuming the pretraining at step %d (%s)", policy_type, start, state_path)
    else:
        history["held_out"].append({"step": 0, **evaluate(policy, head, pre, held, held_labels, rows)})

    def save(step: int) -> None:
        payload = {
            "fingerprint": fingerprint,
            "step": step,
            "policy": policy.state_dict(),
            "head": head.state_dict(),
            "optimizer": optimizer.state_dict(),
            "history": history,
        }
        _save_state(state_path, payload)

    t0 = time.time()
    bar = tqdm(range(start, spec.steps), initial=start, total=spec.steps, desc=f"pretrain {policy_type}", unit="step")
    for step in bar:
        policy.train()
        for group in optimizer.param_groups:
            group["lr"] = learning_rate(spec, step)
        scene_index, object_index = step_rows(spec, step, usable, visible)
        logits = grounding_logits(policy, head, pre(raw_rows(train, scene_index, object_index)), rows_per_image=2)
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels[scene_index, object_index].float())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, GRAD_CLIP)
        optimizer.step()
        history["loss"].append(loss.item())
        done = step + 1
        if done % spec.save_freq == 0 or done == spec.steps:
            history["held_out"].append({"step": done, **evaluate(policy, head, pre, held, held_labels, rows)})
            history["seconds"] += time.time() - t0
            t0 = time.time()
            save(done)
            h = history["held_out"][-1]
            bar.set_postfix(
                loss=f"{np.mean(history['loss'][-spec.save_freq :]):.3f}",
                target=f"{h['target']['top_patch_hit']:.2f}",
                distractor=f"{h['distractor']['top_patch_hit']:.2f}",
            )
        if on_step is not None:
            on_step(done)
    bar.close()
    history["seconds"] += time.time() - t0
    policy.eval()
    return write_base(policy_type, spec, policy, pre, post, base_dir, fingerprint, history, train, held, rows)


def write_base(policy_type, spec, policy, pre, post, base_dir, fingerprint, history, train, held, rows) -> dict:
    """The policy and its processors at ``base_dir`` (via a sibling folder, renamed into place), with its record."""
    tmp = base_dir.with_name(f".{base_dir.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    policy.save_pretrained(tmp)
    pre.save_pretrained(tmp)
    post.save_pretrained(tmp)
    trained = sum(p.numel() for p in vlm_module(policy).parameters())
    final = history["held_out"][-1]
    record = {
        "policy_type": policy_type,
        "what": (
            "the tiny TAG policy with its VLM pretrained on grounding (per-patch coverage of the named block from "
            "the image tokens after the prefix; the head is dropped) and the action expert as LeRobot initialises it"
        ),
        "fingerprint": fingerprint,
        "recipe": asdict(spec),
        "image_size": int(policy.config.image_features["observation.images.front"].shape[-1]),
        "tokenizer": policy.config.resolved_tokenizer_name,
        "data": {
            "settings": list(spec.settings),
            "training_reset_seeds": [spec.train_seeds.start, spec.train_seeds.stop - 1],
            "held_out_reset_seeds": [spec.held_out_seeds.start, spec.held_out_seeds.stop - 1],
            "training_scenes": len(train),
            "held_out_scenes": len(held),
            "held_out_rows": len(rows[0]),
            "scene_episode_seeds_sha256": provenance_sha(np.concatenate([train.episode_seeds, held.episode_seeds])),
        },
        "steps": spec.steps,
        "rows_seen": spec.steps * spec.batch_size,
        "final_loss": float(np.mean(history["loss"][-min(len(history["loss"]), spec.save_freq) :])),
        "held_out": {k: v for k, v in final.items() if k != "step"},
        "held_out_curve": history["held_out"],
        "minutes": round(history["seconds"] / 60, 2),
        "vlm_parameters": trained,  # optimised (its unused lm_head gets no gradient)
        "other_parameters": sum(p.numel() for p in policy.parameters()) - trained,
        "model_sha256": provenance.sha256_file(tmp / "model.safetensors"),
        "software": provenance.software_versions(),
        "git": provenance.git_state(Path(__file__).resolve().parent, package=True),
        "cpu": provenance.cpu_model(),
        "torch_threads": spec.torch_threads,
    }
    write_atomic(tmp / RECORD, (json.dumps(record, indent=1) + "\n").encode())
    shutil.rmtree(base_dir, ignore_errors=True)  # an earlier, incomplete base
    base_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp.rename(base_dir)
    logger.info(
        "%s base at %s: held-out top-patch hit %.2f naming the target, %.2f naming a distractor (chance %.2f / %.2f)",
        policy_type,
        base_dir,
        record["held_out"]["target"]["top_patch_hit"],
        record["held_out"]["distractor"]["top_patch_hit"],
        record["held_out"]["target"]["chance"],
        record["held_out"]["distractor"]["chance"],
    )
    return record


def provenance_sha(values: np.ndarray) -> str:
    """The sha256 of int64 values (the scenes' episode seeds: which scenes, whatever the cache)."""
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(values, dtype=np.int64).tobytes()).hexdigest()
