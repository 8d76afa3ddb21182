"""Counterfactual frames kept beside a LeRobot dataset and read only for the samples that use them.

LeRobot's reader decodes every stored feature of every sample, and it fetches the rows of the action
chunk as whole rows, so an ``_erased`` image feature is decoded ``1 + chunk_size`` times per sample
although the swap uses it for about one sample in ten (+21% time per training step at 64 px, see
``benchmarks/train_overhead.py``). Frames stored here instead are PNG bytes in one Arrow IPC file per
episode, memory-mapped and addressed by the dataset's absolute ``index``; the swap step decodes only
the frames it swaps in. The store lives inside the dataset root, so ``push_to_hub`` uploads it and a
full download brings it back:

    counterfactual/info.json                                  {"streams": {key: {"shape": [H, W, C]}}}
    counterfactual/<key>/chunk-000/episode-000123.arrow       index (int64), png (binary), state

``state`` (the frame's ``observation.state``) lets a reader check that a frame belongs to the sample
it is swapped into, so a store left behind by an edited dataset fails loudly instead of training on
other frames.
"""

from __future__ import annotations

import io
import json
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import torch
from PIL import Image

from ..atomic import write_atomic

STORE_DIR = "counterfactual"
INFO_FILE = "info.json"
EPISODES_PER_CHUNK = 1000
# A frame's state must match the sample's within this (float32 round trip).
STATE_ATOL = 1e-5


def store_dir(root: str | Path) -> Path:
    return Path(root) / STORE_DIR


def episode_path(root: str | Path, key: str, episode_index: int) -> Path:
    chunk = episode_index // EPISODES_PER_CHUNK
    return store_dir(root) / key / f"chunk-{chunk:03d}" / f"episode-{episode_index:06d}.arrow"


def has_store(root: str | Path) -> bool:
    return (store_dir(root) / INFO_FILE).is_file()


def hwc_shape(feature: Mapping) -> list[int]:
    """A LeRobot feature's shape as the store's (H, W, C), whichever order its ``names`` give."""
    shape = [int(x) for x in feature["shape"]]
    return [shape[1], shape[2], shape[0]] if list(feature.get("names") or [])[:1] == ["channels"] else shape


def download_hint(root: str | Path, repo_id: str | None = None) -> str:
    """The fix for a store a hub download left out: LeRobot fetches only the data and video files of
    the episodes asked for (``--dataset.episodes``), never this folder."""
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION
    from lerobot.utils.constants import HF_LEROBOT_HUB_CACHE

    cache = Path(HF_LEROBOT_HUB_CACHE)
    in_cache = Path(root).is_relative_to(cache)  # no --dataset.root: a snapshot of LeRobot's hub cache
    where = (
        f"--cache-dir {cache} --revision {CODEBASE_VERSION} (or your --dataset.revision)"
        if in_cache
        else f"--local-dir {root}"
    )
    return (
        f"If the dataset came from the hub with --dataset.episodes, fetch its {STORE_DIR}/ folder: "
        f"hf download {repo_id or '<repo_id>'} --repo-type dataset --include '{STORE_DIR}/*' {where}"
    )


def encode_png(frame: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def write_table(path: Path, table: pa.Table) -> None:
    """One episode's stream as an Arrow IPC file, written whole."""
    sink = pa.BufferOutputStream()
    with pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)
    write_atomic(path, sink.getvalue().to_pybytes())


class FrameStoreWriter:
    """Writes one episode of counterfactual frames at a time, each file atomically.

    Call :meth:`write_episode` *before* LeRobot's ``save_episode``: an episode cut off in between is
    recorded again under the same index on resume, and its file is simply replaced.
    """

    def __init__(self, root: str | Path, shapes: Mapping[str, Sequence[int]]):
        self.root = Path(root)
        self.shapes = {k: [int(s) for s in v] for k, v in shapes.items()}
        info_path = store_dir(self.root) / INFO_FILE
        want = {k: {"shape": s} for k, s in self.shapes.items()}
        if not info_path.is_file():
            write_atomic(info_path, json.dumps({"streams": want}, indent=2).encode())
        elif (have := json.loads(info_path.read_text())["streams"]) != want:
            raise ValueError(
                f"the counterfactual frame store at {info_path.parent} holds {have}, this run would write "
                f"{want}; resume with the same streams and image size, or record to a new --root."
            )

    def write_episode(
        self,
        episode_index: int,
        first_index: int,
        frames: Mapping[str, Sequence[np.ndarray]],
        states: Sequence[np.ndarray] | None = None,
    ) -> None:
        for key, shape in self.shapes.items():
            stream = frames[key]
            bad = [i for i, f in enumerate(stream) if list(np.shape(f)) != shape]
            if bad:
                raise ValueError(f"{key}: frame {bad[0]} has shape {list(np.shape(stream[bad[0]]))}, expected {shape}")
            columns = {
                "index": pa.array(np.arange(first_index, first_index + len(stream), dtype=np.int64)),
                "png": pa.array([encode_png(f) for f in stream], type=pa.binary()),
            }
            if states is not None:
                columns["state"] = pa.array(
                    [np.asarray(s, dtype=np.float32) for s in states], type=pa.list_(pa.float32())
                )
            write_table(episode_path(self.root, key, episode_index), pa.table(columns))


class FrameStore:
    """Random access to stored frames by (episode, absolute index), as LeRobot's float CHW images."""

    def __init__(self, root: str | Path, max_open_episodes: int = 256, repo_id: str | None = None):
        self.root, self.repo_id = Path(root), repo_id
        info_path = store_dir(self.root) / INFO_FILE
        if not info_path.is_file():
            raise FileNotFoundError(
                f"no counterfactual frame store at {info_path.parent}. {download_hint(self.root, repo_id)}"
            )
        self.shapes = {k: v["shape"] for k, v in json.loads(info_path.read_text())["streams"].items()}
        self._open: OrderedDict[tuple[str, int], pa.Table] = OrderedDict()
        self._max_open = max_open_episodes

    def __contains__(self, key: str) -> bool:
        return key in self.shapes

    def _episode(self, key: str, episode_index: int) -> pa.Table:
        cache_key = (key, episode_index)
        table = self._open.get(cache_key)
        if table is None:
            path = episode_path(self.root, key, episode_index)
            if not path.is_file():
                raise FileNotFoundError(
                    f"the counterfactual frame store has no {key} frames for episode {episode_index} ({path}); "
                    "it was recorded for fewer episodes than the dataset holds. Record or synthesize the "
                    f"streams again for the whole dataset. {download_hint(self.root, self.repo_id)}"
                )
            table = pa.ipc.open_file(pa.memory_map(str(path))).read_all()
            self._open[cache_key] = table
            if len(self._open) > self._max_open:
                self._open.popitem(last=False)
        else:
            self._open.move_to_end(cache_key)
        return table

    def read(
        self, key: str, episodes: Sequence[int], indices: Sequence[int], states: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Frames of ``key`` at absolute ``indices`` of ``episodes``: float32 (N, C, H, W) in [0, 1].

        ``states`` (N, D), the samples' ``observation.state``, are checked against the stored ones.
        """
        if key not in self.shapes:
            raise KeyError(f"the counterfactual frame store at {self.root} has no {key} (it has {sorted(self.shapes)})")
        out = []
        for n, (ep, idx) in enumerate(zip(episodes, indices, strict=True)):
            table = self._episode(key, int(ep))
            first = table.column("index")[0].as_py()
            row = int(idx) - first
            if not 0 <= row < table.num_rows or table.column("index")[row].as_py() != int(idx):
                raise ValueError(
                    f"the counterfactual frame store's episode {ep} of {key} covers indices {first}.."
                    f"{first + table.num_rows - 1}, not {idx}: the dataset changed after the streams were "
                    "stored (episodes deleted or merged). Record or synthesize the streams again."
                )
            if states is not None and "state" in table.column_names:
                stored = torch.tensor(table.column("state")[row].as_py())
                if stored.shape != states[n].shape or not torch.allclose(
                    stored, states[n].float().cpu(), atol=STATE_ATOL
                ):
                    raise ValueError(
                        f"the counterfactual frame for index {idx} (episode {ep}) at {self.root} was stored for a "
                        "different state than the sample's: the store belongs to another dataset or to an "
                        "earlier version of this one. Record or synthesize the streams again."
                    )
            png = table.column("png")[row].as_buffer()
            image = np.array(Image.open(io.BytesIO(png)).convert("RGB"))
            out.append(torch.from_numpy(image).permute(2, 0, 1))
        return torch.stack(out).float().div_(255.0)
