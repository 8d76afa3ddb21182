"""The training-time counterfactual swap: a registered processor step in the tag_pi0 preprocessor."""

import shutil

import pytest
import torch

from lerobot.lerobot_types import TransitionKey
from lerobot.processor import ProcessorStepRegistry
from lerobot.processor.converters import batch_to_transition

from lerobot_tag import naming
from lerobot_tag.counterfactual import (
    COUNTERFACTUAL_SWAP_STEP,
    SWAPPED_KEY,
    CounterfactualSwapProcessorStep,
    training_context,
)
from lerobot_tag.counterfactual.training_context import TrainingContext
from lerobot_tag.datasets.frame_store import FrameStore, FrameStoreWriter, download_hint
from lerobot_tag.policies.tag_pi0.processor_tag_pi0 import make_tag_pi0_pre_post_processors

from .helpers import FRONT, WRIST, make_config, raw_observation


def training_batch(n, seed=0):
    batch = raw_observation(n, seed=seed)
    batch["action"] = torch.zeros(n, 8, 4)
    return batch


def test_swap_hits_about_ten_percent_and_only_guided_cameras():
    torch.manual_seed(0)
    pre, _ = make_tag_pi0_pre_post_processors(make_config())
    n = 4000
    batch = training_batch(n)
    out = pre(dict(batch))
    swapped = out[SWAPPED_KEY]
    rate = swapped.float().mean().item()
    assert 0.085 < rate < 0.115, rate  # binomial(4000, 0.1): +-3.2 sigma
    erased = batch[naming.erased_key(FRONT)]
    assert torch.equal(out[FRONT][swapped], erased[swapped])
    assert torch.equal(out[FRONT][~swapped], batch[FRONT][~swapped])
    assert torch.equal(out[WRIST], batch[WRIST])  # never the wrist camera
    assert not any(naming.is_counterfactual_key(k) for k in out)  # streams dropped on training batches


def test_no_swap_at_inference_even_with_erased_streams():
    pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=1.0))
    obs = raw_observation(16)
    out = pre(dict(obs))
    assert torch.equal(out[FRONT], obs[FRONT])
    assert torch.equal(out[naming.erased_key(FRONT)], obs[naming.erased_key(FRONT)])  # kept for uncond_mode=erase
    assert SWAPPED_KEY not in out


def test_training_without_erased_streams_fails_clearly_unless_prob_is_zero():
    batch = training_batch(4)
    del batch[naming.erased_key(FRONT)]
    pre, _ = make_tag_pi0_pre_post_processors(make_config())
    with pytest.raises(ValueError, match="counterfactual_prob=0"):
        pre(dict(batch))
    pre0, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=0.0))
    out = pre0(dict(batch))
    assert torch.equal(out[FRONT], batch[FRONT])


def test_step_is_registered_and_saved_with_the_pipeline(tmp_path):
    assert ProcessorStepRegistry.get(COUNTERFACTUAL_SWAP_STEP) is CounterfactualSwapProcessorStep
    pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=0.3))
    pre.save_pretrained(tmp_path)
    from lerobot.processor import PolicyProcessorPipeline

    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename=f"{pre.name}.json")
    steps = [s for s in loaded.steps if isinstance(s, CounterfactualSwapProcessorStep)]
    assert len(steps) == 1 and steps[0].prob == 0.3 and steps[0].guided_cameras == [FRONT]
    with pytest.raises(ValueError, match="wrist"):
        CounterfactualSwapProcessorStep(guided_cameras=[WRIST])


def _store_batch(tmp_path, n=400, episodes=4):
    """A training batch without ``_erased`` and a frame store of the same samples (shuffled, as a loader
    delivers them), with the erased frames quantised to uint8 as PNG stores them."""
    batch = training_batch(n)
    erased = (batch.pop(naming.erased_key(FRONT)) * 255).round().to(torch.uint8)
    per = n // episodes
    writer = FrameStoreWriter(tmp_path, {naming.erased_key(FRONT): (64, 64, 3)})
    for ep in range(episodes):
        rows = range(ep * per, (ep + 1) * per)
        frames = [erased[i].permute(1, 2, 0).numpy() for i in rows]
        writer.write_episode(
            ep,
            ep * per,
            {naming.erased_key(FRONT): frames},
            states=[batch["observation.state"][i].numpy() for i in rows],
        )
    order = torch.randperm(n, generator=torch.Generator().manual_seed(1))
    batch = {k: (v[order] if torch.is_tensor(v) else v) for k, v in batch.items()}
    batch["index"] = order.clone()
    batch["episode_index"] = order // per
    return batch, erased[order].float() / 255


def test_swap_reads_the_frame_store_only_for_swapped_samples(tmp_path, monkeypatch):
    batch, erased = _store_batch(tmp_path)
    reads = []
    original = FrameStore.read
    monkeypatch.setattr(
        FrameStore,
        "read",
        lambda self, key, eps, idx, states=None: reads.append(len(idx)) or original(self, key, eps, idx, states),
    )
    torch.manual_seed(0)
    pre, _ = make_tag_pi0_pre_post_processors(make_config(), frames_root=str(tmp_path))
    out = pre(dict(batch))
    swapped = out[SWAPPED_KEY]
    assert 20 < swapped.sum() < 60 and reads == [int(swapped.sum())]  # only the swapped samples are read
    assert torch.equal(out[FRONT][swapped], erased[swapped])  # each sample got its own frame
    assert torch.equal(out[FRONT][~swapped], batch[FRONT][~swapped])
    assert torch.equal(out[WRIST], batch[WRIST])


def test_the_store_swap_handles_an_observation_window_of_one_frame(tmp_path):
    """SmolVLA's observation_delta_indices=[0] makes LeRobot deliver cameras (B, 1, C, H, W) and the
    state (B, 1, D); a longer window is refused, since the store holds each sample's own frame only."""
    batch, erased = _store_batch(tmp_path, n=40, episodes=2)
    windowed = {k: (v[:, None] if k in (FRONT, WRIST, "observation.state") else v) for k, v in batch.items()}
    step = CounterfactualSwapProcessorStep(prob=0.5, guided_cameras=[FRONT], frames_root=str(tmp_path))
    torch.manual_seed(0)
    out = step(batch_to_transition(dict(windowed)))[TransitionKey.OBSERVATION]
    swapped = out[FRONT].flatten(1).ne(windowed[FRONT].flatten(1)).any(1)
    assert out[FRONT].shape == windowed[FRONT].shape and 5 < swapped.sum() < 35
    assert torch.equal(out[FRONT][swapped, 0], erased[swapped])
    two = dict(windowed, **{FRONT: windowed[FRONT].expand(-1, 2, -1, -1, -1)})
    with pytest.raises(ValueError, match="window of 2 frames"):
        step(batch_to_transition(two))


def test_a_loaded_swap_step_follows_the_run_being_trained(tmp_path):
    """A pipeline loaded from a checkpoint holds the saving run's probability and no dataset path; the
    policy that make_policy builds for this run registers its own, and the step follows them."""
    batch, erased = _store_batch(tmp_path)
    pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=0.0))  # as saved earlier
    assert torch.equal(pre(dict(batch))[FRONT], batch[FRONT])
    training_context.register(TrainingContext(tmp_path, 1.0, (FRONT,)))
    try:
        out = pre(dict(batch))
        assert torch.equal(out[FRONT], erased) and torch.equal(out[WRIST], batch[WRIST])
        batch["observation.state"] = batch["observation.state"] + 1  # the store of another dataset
        with pytest.raises(ValueError, match="different state"):
            pre(dict(batch))
    finally:
        training_context.register(None)
    pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=1.0))
    with pytest.raises(ValueError, match="no dataset root is known"):
        pre(dict(batch))


def test_a_store_left_out_of_a_download_names_the_command_that_fetches_it(tmp_path):
    """LeRobot downloads only the data and videos of ``--dataset.episodes``, never ``counterfactual/``."""
    batch, _ = _store_batch(tmp_path / "full")
    pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=1.0))
    fetch = f"hf download user/clutter --repo-type dataset --include 'counterfactual/*' --local-dir {tmp_path}"
    training_context.register(TrainingContext(tmp_path, 1.0, (FRONT,), repo_id="user/clutter"))
    try:
        with pytest.raises(ValueError, match="neither the batch nor the frame store") as err:
            pre(dict(batch))
        assert fetch in str(err.value)
        (tmp_path / "counterfactual" / naming.erased_key(FRONT)).mkdir(parents=True)  # one episode of four
        shutil.copy(tmp_path / "full" / "counterfactual" / "info.json", tmp_path / "counterfactual")
        shutil.copytree(
            tmp_path / "full" / "counterfactual" / naming.erased_key(FRONT) / "chunk-000",
            tmp_path / "counterfactual" / naming.erased_key(FRONT) / "chunk-000",
        )
        (tmp_path / "counterfactual" / naming.erased_key(FRONT) / "chunk-000" / "episode-000002.arrow").unlink()
        with pytest.raises(FileNotFoundError, match="no observation.images.front_erased frames for episode 2") as err:
            pre(dict(batch))
        assert fetch in str(err.value)
        from lerobot.utils.constants import HF_LEROBOT_HUB_CACHE  # no --dataset.root: the hub cache

        assert f"--cache-dir {HF_LEROBOT_HUB_CACHE} --revision v3.0" in download_hint(
            HF_LEROBOT_HUB_CACHE / "datasets--user--clutter" / "snapshots" / "abc", "user/clutter"
        )
    finally:
        training_context.register(None)


def test_make_policy_registers_the_runs_swap_settings_and_dataset(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy

    from .dataset_helpers import write_dataset

    root = write_dataset(tmp_path / "data", episodes=1, frames=3)
    try:
        make_policy(
            make_config(counterfactual_prob=0.3, input_features={}, output_features={}),
            ds_meta=LeRobotDatasetMetadata("local/tag_test", root=root),
        )
        assert training_context.current() == TrainingContext(root, 0.3, (FRONT,), repo_id="local/tag_test")
    finally:
        training_context.register(None)


def _brightness_transforms():
    from lerobot.transforms.transforms import ImageTransformConfig, ImageTransforms, ImageTransformsConfig

    return ImageTransforms(
        ImageTransformsConfig(
            enable=True,
            max_num_transforms=1,
            tfs={"brightness": ImageTransformConfig(weight=1.0, type="ColorJitter", kwargs={"brightness": (0.5, 1.5)})},
        )
    )


def test_swapped_store_frames_get_the_datasets_image_transforms(tmp_path):
    """Through LeRobot's reader and make_policy: the wrist camera (transformed by the reader) and the front
    frames swapped in from the store (transformed by the swap step) get the same brightness statistics;
    without transforms the swapped frames are the stored ones. Feature-stored streams are transformed by
    LeRobot's reader itself, as one of its cameras."""
    from scipy.stats import ks_2samp

    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_policy

    from .dataset_helpers import write_dataset

    root = write_dataset(tmp_path / "data", erased_storage="sidecar", episodes=2, frames=12)
    raw = LeRobotDataset("local/tag_test", root=root)
    augmented = LeRobotDataset("local/tag_test", root=root, image_transforms=_brightness_transforms())
    store = FrameStore(root)

    def build_policy(dataset):  # as lerobot-train's train() does, with the dataset in a local variable
        return make_policy(
            make_config(counterfactual_prob=1.0, input_features={}, output_features={}), ds_meta=dataset.meta
        )

    erased = naming.erased_key(FRONT)
    try:
        build_policy(augmented)
        assert training_context.current().image_transforms is augmented.image_transforms
        pre, _ = make_tag_pi0_pre_post_processors(make_config(counterfactual_prob=1.0))
        wrist_ratio, front_ratio = [], []
        torch.manual_seed(0)
        for _ in range(4):  # epochs: fresh transforms every time
            loader = torch.utils.data.DataLoader(augmented, batch_size=8, shuffle=True)
            for batch in loader:
                index, episode = batch["index"].tolist(), batch["episode_index"].tolist()
                out = pre(dict(batch))
                reference = {i: raw[i] for i in index}
                stored = store.read(erased, episode, index)
                for row, i in enumerate(index):
                    wrist_ratio.append((out[WRIST][row].mean() / reference[i][WRIST].mean()).item())
                    front_ratio.append((out[FRONT][row].mean() / stored[row].mean()).item())
        wrist_ratio, front_ratio = torch.tensor(wrist_ratio), torch.tensor(front_ratio)
        assert wrist_ratio.std() > 0.1 and front_ratio.std() > 0.1  # both transformed
        assert ks_2samp(wrist_ratio.numpy(), front_ratio.numpy()).pvalue > 0.001
        assert abs(wrist_ratio.mean() - front_ratio.mean()) < 0.08

        build_policy(raw)  # no transforms: the swapped frames are exactly the stored ones
        assert training_context.current().image_transforms is None
        batch = next(iter(torch.utils.data.DataLoader(raw, batch_size=8)))
        out = pre(dict(batch))
        assert torch.equal(out[FRONT], store.read(erased, batch["episode_index"].tolist(), batch["index"].tolist()))
    finally:
        training_context.register(None)

    as_feature = write_dataset(tmp_path / "features", erased_storage="image", episodes=1, frames=4)
    raw = LeRobotDataset("local/tag_test", root=as_feature)[0]
    torch.manual_seed(0)
    transformed = LeRobotDataset("local/tag_test", root=as_feature, image_transforms=_brightness_transforms())[0]
    assert not torch.equal(transformed[erased], raw[erased])


def test_ranks_draw_independent_swaps_from_one_global_stream(monkeypatch):
    from lerobot_tag.counterfactual import swap

    torch.manual_seed(3)
    reference = torch.rand(2 * 64) < 0.5
    masks = []
    for rank in (0, 1):
        monkeypatch.setattr(swap, "_rank_and_world_size", lambda rank=rank: (rank, 2))
        torch.manual_seed(3)  # LeRobot seeds every rank alike
        masks.append(swap.draw_swaps(64, 0.5))
    assert not torch.equal(masks[0], masks[1])
    assert torch.equal(torch.cat(masks), reference)  # together: one draw over the global batch
    monkeypatch.setattr(swap, "_rank_and_world_size", lambda: (0, 1))
    torch.manual_seed(3)
    assert torch.equal(swap.draw_swaps(64, 0.5), torch.rand(64, generator=torch.Generator().manual_seed(3)) < 0.5)
