"""``lerobot-tag-sidecar``: move a dataset's counterfactual features into its frame store.

    lerobot-tag-sidecar --repo_id=me/pick_place_tag --root=data/pick_place_tag \
        --output_root=data/pick_place_tag_fast

LeRobot's reader decodes every feature of every training sample, so ``_erased`` / ``_background`` /
``_target_mask`` streams stored as features (``lerobot-tag-synthesize``'s output, merged shards,
datasets from other tools) slow down training although the swap uses one sample in ten. This writes a
copy without those features (LeRobot's own ``remove_feature``) and their frames into the copy's
frame store (:mod:`.frame_store`), where the swap step reads only the frames it swaps in. Run it
after merging shards: the store is keyed by the final frame indices. A rerun after an interruption
keeps the copy and the episodes already stored.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from lerobot.configs import parser
from lerobot.datasets.dataset_tools import remove_feature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import OBS_STATE

from .. import naming
from ..datasets import episode_io
from ..datasets.frame_store import FrameStoreWriter, episode_path, hwc_shape

logger = logging.getLogger(__name__)


@dataclass
class SidecarConfig:
    repo_id: str = ""
    root: str | None = None  # the source dataset (default: $HF_LEROBOT_HOME/<repo_id>); never written
    output_root: str = ""  # the copy without the stream features, with the frame store
    output_repo_id: str | None = None  # default: <repo_id>

    def __post_init__(self):
        if not self.repo_id or not self.output_root:
            raise ValueError("--repo_id and --output_root are required (the source dataset and where the copy goes).")
        if self.root and Path(self.root).resolve() == Path(self.output_root).resolve():
            raise ValueError("--output_root must differ from --root: the source dataset is never modified.")


def move_streams_to_store(cfg: SidecarConfig) -> Path:
    source = LeRobotDataset(cfg.repo_id, root=cfg.root)
    keys = [k for k in source.meta.features if naming.is_counterfactual_key(k)]
    if not keys:
        raise ValueError(
            f"{cfg.repo_id} has no counterfactual features (keys ending in _erased, _background or "
            "_target_mask); add them with lerobot-tag-synthesize first."
        )
    out = Path(cfg.output_root)
    if not (out / "meta" / "info.json").is_file():
        logger.info("copying %s without %s to %s", cfg.repo_id, keys, out)
        remove_feature(source, keys, output_dir=out, repo_id=cfg.output_repo_id or cfg.repo_id)
    writer = FrameStoreWriter(out, {k: hwc_shape(source.meta.features[k]) for k in keys})
    todo = [e for e in range(source.meta.total_episodes) if not all(episode_path(out, k, e).is_file() for k in keys)]
    for ep in tqdm(todo, desc="storing counterfactual frames", unit="ep"):
        items = episode_io.read_episode(source, ep)
        states = [it[OBS_STATE].numpy() for it in items] if OBS_STATE in source.meta.features else None
        writer.write_episode(
            ep, int(items[0]["index"]), {k: list(episode_io.camera_frames(items, k)) for k in keys}, states=states
        )
    return out


# No ``from __future__ import annotations`` in this module: parser.wrap reads the real annotation.
@parser.wrap()
def sidecar_cli(cfg: SidecarConfig) -> None:
    out = move_streams_to_store(cfg)
    print(f"dataset without counterfactual features, with its frame store, at {out}")


def main() -> None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    sidecar_cli()


if __name__ == "__main__":
    main()
