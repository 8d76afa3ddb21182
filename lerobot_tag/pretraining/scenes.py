"""The pretraining's scenes: tag_clutter first frames with an exact mask of every block, cached on disk.

Each scene is :class:`lerobot_tag.attention.scene.SceneMaker`'s (the same env, reset seed and masks as
``lerobot-tag-attention`` reads): the front and wrist cameras and the state as the policy sees them at an
episode's first step, which pixels show which block (the target's mask is the env's own ``_target_mask``
stream, the distractors' one segmentation render, occluded pixels excluded), and the instruction that names
each block (the env's own words, :func:`lerobot_tag.envs.tasks.instruction`).

Scene ``i`` of a set is setting ``settings[i % len(settings)]`` at reset seed ``first_seed + i``. The set is
made in shards of :data:`SHARD` scenes, each written whole (:mod:`lerobot_tag.atomic`), so an interrupted
run keeps its finished shards and a rerun makes only the rest.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..atomic import write_atomic
from ..envs.settings import parse_setting
from ..envs.tasks import MAX_DISTRACTORS, instruction, parse_task

SHARD = 100  # scenes per cache file
MAX_OBJECTS = 1 + MAX_DISTRACTORS
NO_OBJECT = -1
_FIELDS = ("front", "wrist", "state", "objects", "instructions", "settings", "reset_seeds", "episode_seeds")


@dataclass
class SceneSet:
    """``N`` scenes; object 0 is each scene's target, objects 1.. its distractors in layout order."""

    front: np.ndarray  # (N, H, W, 3) uint8: the front camera
    wrist: np.ndarray  # (N, H, W, 3) uint8: the wrist camera
    state: np.ndarray  # (N, 4) float32: observation.state
    objects: np.ndarray  # (N, H, W) int8: the object each pixel shows (NO_OBJECT: none)
    instructions: np.ndarray  # (N, MAX_OBJECTS) str: the instruction naming each object ("" past the scene's)
    settings: np.ndarray  # (N,) str
    reset_seeds: np.ndarray  # (N,) int64
    episode_seeds: np.ndarray  # (N,) int64: the env's episode seed (what lerobot-eval's cells record)

    def __len__(self) -> int:
        return len(self.reset_seeds)

    @property
    def num_objects(self) -> np.ndarray:
        """(N,) objects in each scene."""
        return (self.instructions != "").sum(axis=1)

    def object_masks(self) -> np.ndarray:
        """(N, MAX_OBJECTS, H, W) bool: each object's pixels."""
        return self.objects[:, None] == np.arange(MAX_OBJECTS, dtype=self.objects.dtype)[None, :, None, None]

    def select(self, index) -> SceneSet:
        return SceneSet(*(getattr(self, f)[index] for f in _FIELDS))

    @classmethod
    def concatenate(cls, parts: list[SceneSet]) -> SceneSet:
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS))

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez_compressed(buf, **{f: getattr(self, f) for f in _FIELDS})
        return buf.getvalue()

    @classmethod
    def load(cls, path: Path) -> SceneSet:
        with np.load(path) as data:
            return cls(*(data[f] for f in _FIELDS))


def scene_setting(settings: list[str], index: int) -> str:
    return settings[index % len(settings)]


class SceneSource:
    """Renders scenes of a set, one env per setting (made on first use); close it (or use ``with``) when done."""

    def __init__(self, settings: list[str], first_seed: int, image_size: int):
        self.settings, self.first_seed, self.image_size = list(settings), first_seed, image_size
        self._makers: dict = {}

    def scenes(self, start: int, count: int) -> SceneSet:
        """Scenes ``start .. start + count - 1`` of the set (see the module docstring)."""
        rows = [self._row(i) for i in range(start, start + count)]
        return SceneSet(*(np.stack(col) for col in zip(*rows, strict=True)))

    def _row(self, index: int) -> tuple:
        from ..attention.scene import SceneMaker

        name = scene_setting(self.settings, index)
        if name not in self._makers:
            self._makers[name] = SceneMaker(name, image_size=self.image_size)
        maker = self._makers[name]
        scene = maker.scene(self.first_seed + index)
        family = parse_task(parse_setting(name).task)[0]
        names = [instruction(family, obj) for obj in maker.env.layout.objects]
        if names[0] != scene.instruction:
            raise RuntimeError(f"the env's instruction {scene.instruction!r} is not its target's {names[0]!r}")
        objects = np.full(scene.target_mask.shape, NO_OBJECT, dtype=np.int8)
        for k, mask in enumerate([scene.target_mask, *scene.distractor_masks]):
            objects[mask] = k
        wrist = scene.observation["observation.images.wrist"][0].permute(1, 2, 0).numpy()
        return (
            scene.image,
            np.round(wrist * 255).astype(np.uint8),  # LeRobot's uint8 / 255, inverted exactly
            scene.observation["observation.state"][0].numpy().astype(np.float32),
            objects,
            np.array(names + [""] * (MAX_OBJECTS - len(names)), dtype="<U64"),
            np.array(name),
            np.int64(scene.reset_seed),
            np.int64(scene.episode_seed),
        )

    def close(self) -> None:
        for maker in self._makers.values():
            maker.close()
        self._makers = {}

    def __enter__(self) -> SceneSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def scene_dir(root: Path, settings: list[str], first_seed: int, image_size: int) -> Path:
    return Path(root) / f"{'+'.join(settings)}_{image_size}px_seed{first_seed}"


def load_scenes(root: Path, settings: list[str], first_seed: int, count: int, image_size: int, desc: str) -> SceneSet:
    """``count`` scenes of the set from the cache under ``root``, making (and caching) the shards it lacks."""
    folder = scene_dir(root, settings, first_seed, image_size)
    parts, todo = [], []
    for start in range(0, count, SHARD):
        n = min(SHARD, count - start)
        path = folder / f"shard_{start:08d}.npz"
        cached = SceneSet.load(path) if path.is_file() else None
        if cached is not None and len(cached) >= n:
            parts.append(cached.select(slice(0, n)))
        else:
            parts.append(None)
            todo.append((len(parts) - 1, start, n, path))
    with (
        SceneSource(settings, first_seed, image_size) as source,
        tqdm(total=sum(n for _, _, n, _ in todo), desc=desc, unit="scene", disable=not todo) as bar,
    ):
        for slot, start, n, path in todo:
            shard = source.scenes(start, n)
            write_atomic(path, shard.to_bytes())
            parts[slot] = shard
            bar.update(n)
    scenes = SceneSet.concatenate(parts)
    expected = np.arange(first_seed, first_seed + count)
    if not np.array_equal(scenes.reset_seeds, expected):
        raise RuntimeError(f"the scene cache under {folder} holds other seeds than {first_seed}..; delete it")
    return scenes
