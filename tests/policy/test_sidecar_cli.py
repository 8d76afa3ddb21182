"""``lerobot-tag-sidecar``: a dataset's counterfactual features moved into its frame store."""

import pytest
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming
from lerobot_tag.counterfactual.sidecar_cli import SidecarConfig, move_streams_to_store
from lerobot_tag.datasets.frame_store import FrameStore, FrameStoreWriter, episode_path

from .dataset_helpers import write_dataset

ERASED = naming.erased_key("observation.images.front")


def test_features_move_to_the_store_frame_for_frame_and_a_rerun_resumes(tmp_path):
    src = write_dataset(tmp_path / "src", episodes=3, frames=7)
    cfg = SidecarConfig(repo_id="local/tag_test", root=str(src), output_root=str(tmp_path / "out"))
    out = move_streams_to_store(cfg)

    source = LeRobotDataset("local/tag_test", root=src)
    moved = LeRobotDataset("local/tag_test", root=out)
    assert ERASED in source.meta.features and ERASED not in moved.meta.features
    assert moved.num_frames == source.num_frames == 21
    store = FrameStore(out)
    eps = [int(e) for e in moved.hf_dataset["episode_index"][:]]
    got = store.read(ERASED, eps, list(range(21)), states=torch.stack(moved.hf_dataset["observation.state"][:]))
    assert torch.equal(got, torch.stack([source[i][ERASED] for i in range(21)]))

    kept, lost = episode_path(out, ERASED, 0), episode_path(out, ERASED, 2)
    stamp = kept.stat().st_mtime_ns
    lost.unlink()  # as if cut off before the last episode
    move_streams_to_store(cfg)
    assert lost.is_file() and kept.stat().st_mtime_ns == stamp
    assert torch.equal(FrameStore(out).read(ERASED, [2], [20]), source[20][ERASED][None])


def test_sidecar_errors_name_the_fix(tmp_path):
    with pytest.raises(ValueError, match="--output_root must differ"):
        SidecarConfig(repo_id="x", root=str(tmp_path), output_root=str(tmp_path))
    FrameStoreWriter(tmp_path / "store", {ERASED: (64, 64, 3)})
    with pytest.raises(ValueError, match="resume with the same streams and image size"):
        FrameStoreWriter(tmp_path / "store", {ERASED: (32, 32, 3)})  # a resumed run at another size
    plain = write_dataset(tmp_path / "plain", with_erased=False, episodes=1, frames=3)
    with pytest.raises(ValueError, match="lerobot-tag-synthesize"):
        move_streams_to_store(SidecarConfig(repo_id="local/tag_test", root=str(plain), output_root=str(tmp_path / "o")))
