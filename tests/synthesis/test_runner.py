"""The dataset tool: output validity, report, resume after interruption, shards and merging, errors."""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming
from lerobot_tag.synthesis.config import DatasetSpec, OutputSpec, SynthesizeConfig
from lerobot_tag.synthesis.inpaint import make_inpainter
from lerobot_tag.synthesis.pipeline import CounterfactualSynthesizer, PipelineSettings
from lerobot_tag.synthesis.runner import REPORT_NAME, run, shard_episodes

CAM = "observation.images.front"
SMALL = [[10, 10, 18, 18]]


def tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def config(src: Path, out: Path, **kw) -> SynthesizeConfig:
    return SynthesizeConfig(
        dataset=DatasetSpec(repo_id="local/toy_source", root=str(src)),
        output=OutputSpec(root=str(out)),
        cameras="front",
        **kw,
    )


class Counting(CounterfactualSynthesizer):
    """Scripted stages; records which episodes it ran and can fail on one (a simulated kill)."""

    def __init__(self, scripted, interrupt_at=None, verifier_failures=0, drop=()):
        super().__init__(
            parser=scripted.Parser(),
            detector=scripted.Detector({}, default=SMALL),
            tracker=scripted.Tracker(),
            inpainter=make_inpainter("telea"),
            verifier=scripted.Verifier(verifier_failures),
            settings=PipelineSettings(),
        )
        self.ran, self.interrupt_at, self.drop = [], interrupt_at, set(drop)

    def run_episode(self, episode_index, task, frames, streams=("erased", "background")):
        if episode_index == self.interrupt_at:
            raise KeyboardInterrupt("simulated kill")
        self.ran.append(episode_index)
        if episode_index in self.drop:
            self.verifier.failures = 10**9
        result = super().run_episode(episode_index, task, frames, streams)
        self.verifier.failures, self.verifier.calls = 0, 0
        return result


def test_output_dataset_streams_and_report(scripted, toy_source, tmp_path):
    before = tree_digest(toy_source)
    out = tmp_path / "out"
    report = run(config(toy_source, out), synthesizer=Counting(scripted, drop={1}))
    assert tree_digest(toy_source) == before  # the input is never written

    ds = LeRobotDataset("local/toy_source_tag", root=out)
    assert ds.meta.total_episodes == 2 and ds.meta.total_frames == 12
    for key in (naming.erased_key(CAM), naming.target_mask_key(CAM), naming.background_key(CAM)):
        assert key in ds.meta.features and ds.meta.features[key]["shape"] == ds.meta.features[CAM]["shape"]
    item = ds[0]
    mask = item[naming.target_mask_key(CAM)]
    assert set(np.unique(mask.numpy()).round(3)) <= {0.0, 1.0} and mask.sum() > 0
    # erased equals the source outside the mask, and the background is constant over the episode
    src = LeRobotDataset("local/toy_source", root=toy_source)[0][CAM]
    outside = mask < 0.5
    assert np.allclose(item[naming.erased_key(CAM)][outside], src[outside], atol=1 / 255)
    assert np.allclose(ds[0][naming.background_key(CAM)], ds[5][naming.background_key(CAM)])
    assert item["task"] == "pick up the red block" and item["observation.state"].tolist() == [0.0, 0.0]

    assert report["summary"]["kept"] == 2 and report["summary"]["dropped"] == 1
    assert report["summary"]["dropped_episodes"][0]["episode_index"] == 1
    on_disk = json.loads((out / REPORT_NAME).read_text())
    eps = {r["episode_index"]: r for r in on_disk["episodes"]}
    assert eps[0]["output_episode_index"] == 0 and eps[2]["output_episode_index"] == 1
    assert eps[1]["output_episode_index"] is None and "attempts failed" in eps[1]["drop_reason"]
    att = eps[1]["streams"][0]["attempts"]
    assert [a["threshold"] for a in att] == [0.35, 0.4, 0.45]
    assert all(a["verdict"]["passed"] is False for a in att) and att[0]["mask_area_fraction"] > 0
    assert set(report["stage_fps"]) >= {"detect", "track", "inpaint", "verify"}


def test_resume_after_interruption_continues_from_finished_episodes(scripted, toy_source, tmp_path):
    out = tmp_path / "out"
    cfg = config(toy_source, out)
    first = Counting(scripted, interrupt_at=2)
    with pytest.raises(KeyboardInterrupt):
        run(cfg, synthesizer=first)
    assert first.ran == [0, 1] and not out.exists()
    staged = sorted(p.name for p in (cfg.work_dir / "episodes").iterdir())
    assert staged == ["ep_000000.json", "ep_000000.npz", "ep_000001.json", "ep_000001.npz"]

    second = Counting(scripted)
    run(cfg, synthesizer=second)
    assert second.ran == [2]
    assert LeRobotDataset("local/toy_source_tag", root=out).meta.total_episodes == 3

    third = Counting(scripted)  # rerunning a finished run does nothing
    assert run(cfg, synthesizer=third)["summary"]["kept"] == 3 and third.ran == []


def test_a_run_killed_during_assembly_is_rebuilt(scripted, toy_source, tmp_path):
    out = tmp_path / "out"
    cfg = config(toy_source, out)
    partial = tmp_path / ".out.partial"
    (partial / "meta").mkdir(parents=True)
    (partial / "meta" / "info.json").write_text("{torn")
    run(cfg, synthesizer=Counting(scripted))
    assert not partial.exists()
    assert LeRobotDataset("local/toy_source_tag", root=out).meta.total_episodes == 3


def test_resume_refuses_changed_settings(scripted, toy_source, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run(config(toy_source, out), synthesizer=Counting(scripted, interrupt_at=1))
    with pytest.raises(ValueError, match="different settings.*max_attempts"):
        run(config(toy_source, out, max_attempts=5), synthesizer=Counting(scripted))


def test_shards_merge_with_lerobot_aggregation(scripted, toy_source, tmp_path):
    from lerobot.datasets.aggregate import aggregate_datasets

    assert shard_episodes([0, 1, 2], 2, 0) == [0, 1] and shard_episodes([0, 1, 2], 2, 1) == [2]
    roots = []
    for i in range(2):
        root = tmp_path / f"shard{i}"
        cfg = config(toy_source, root, num_shards=2, shard_index=i)
        cfg.output.repo_id = f"local/shard{i}"
        report = run(cfg, synthesizer=Counting(scripted))
        assert report["shard"]["episodes"] == ([0, 1] if i == 0 else [2])
        roots.append(root)
    from lerobot_tag.synthesis.report import merge_run_reports

    merged_report = merge_run_reports([json.loads((r / REPORT_NAME).read_text()) for r in roots])
    assert [e["output_episode_index"] for e in merged_report["episodes"]] == [0, 1, 2]
    assert merged_report["summary"]["kept"] == 3
    merged = tmp_path / "merged"
    aggregate_datasets(["local/shard0", "local/shard1"], "local/merged", roots=roots, aggr_root=merged)
    ds = LeRobotDataset("local/merged", root=merged)
    assert ds.meta.total_episodes == 3 and naming.erased_key(CAM) in ds.meta.features
    assert ds[ds.meta.total_frames - 1]["task"] == "pick up the red block"


def test_sidecar_output_stores_the_frames_the_features_hold(scripted, toy_source, tmp_path):
    """--output.stream_storage=sidecar: the same streams, in the frame store instead of features, keyed by
    the output's indices (episode 1 is dropped, so the output renumbers)."""
    import torch

    from lerobot_tag.datasets.frame_store import FrameStore

    run(config(toy_source, tmp_path / "features"), synthesizer=Counting(scripted, drop={1}))
    cfg = SynthesizeConfig(
        dataset=DatasetSpec(repo_id="local/toy_source", root=str(toy_source)),
        output=OutputSpec(root=str(tmp_path / "store"), stream_storage="sidecar"),
        cameras="front",
    )
    run(cfg, synthesizer=Counting(scripted, drop={1}))
    ref = LeRobotDataset("local/toy_source_tag", root=tmp_path / "features")
    ds = LeRobotDataset("local/toy_source_tag", root=tmp_path / "store")
    keys = [naming.erased_key(CAM), naming.target_mask_key(CAM), naming.background_key(CAM)]
    assert not any(naming.is_counterfactual_key(k) for k in ds.meta.features) and ds.num_frames == ref.num_frames == 12
    store = FrameStore(tmp_path / "store")
    assert sorted(store.shapes) == sorted(keys)
    episodes = [int(e) for e in ds.hf_dataset["episode_index"][:]]
    states = torch.stack(ds.hf_dataset["observation.state"][:])
    for key in keys:
        got = store.read(key, episodes, list(range(ds.num_frames)), states=states)
        assert torch.equal(got, torch.stack([ref[i][key] for i in range(ref.num_frames)])), key


def test_bad_input_errors_name_the_fix(scripted, toy_source, tmp_path):
    with pytest.raises(ValueError, match="--output.root is required"):
        SynthesizeConfig(dataset=DatasetSpec(repo_id="x"))
    with pytest.raises(ValueError, match="overlaps the input"):
        config(toy_source, toy_source / "out")
    with pytest.raises(ValueError, match="--mode"):
        config(toy_source, tmp_path / "o", mode="blur")
    with pytest.raises(ValueError, match="shard_index"):
        config(toy_source, tmp_path / "o", num_shards=2, shard_index=2)
    sidecar = OutputSpec(root=str(tmp_path / "o"), stream_storage="sidecar")
    with pytest.raises(ValueError, match="merge the shards, then run lerobot-tag-sidecar"):
        SynthesizeConfig(dataset=DatasetSpec(repo_id="x"), output=sidecar, num_shards=2)
    with pytest.raises(ValueError, match="choose one of \\['feature', 'sidecar'\\]"):
        SynthesizeConfig(dataset=DatasetSpec(repo_id="x"), output=OutputSpec(root="o", stream_storage="png"))
    with pytest.raises(ValueError, match="not in the dataset"):
        run(
            SynthesizeConfig(
                dataset=DatasetSpec(repo_id="local/toy_source", root=str(toy_source)),
                output=OutputSpec(root=str(tmp_path / "o1")),
                cameras="top",
            ),
            synthesizer=Counting(scripted),
        )
    with pytest.raises(FileNotFoundError, match="not a LeRobotDataset"):
        (tmp_path / "not_a_dataset").mkdir()
        run(config(tmp_path / "not_a_dataset", tmp_path / "o2"), synthesizer=Counting(scripted))
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError, match="already exists"):
        run(config(toy_source, tmp_path / "taken"), synthesizer=Counting(scripted))


def test_video_dataset_in_video_streams_out_masks_as_images(scripted, tmp_path):
    from lerobot_tag.synthesis.toy_dataset import write_toy_dataset

    src = tmp_path / "video_src"
    write_toy_dataset(
        src,
        repo_id="local/toy_video",
        num_episodes=2,
        num_frames=4,
        use_videos=True,
        with_ground_truth=False,
        wrist=True,
    )
    out = tmp_path / "out"
    cfg = SynthesizeConfig(
        dataset=DatasetSpec(repo_id="local/toy_video", root=str(src)), output=OutputSpec(root=str(out))
    )  # default cameras: every non-wrist one
    report = run(cfg, synthesizer=Counting(scripted))
    assert report["cameras"] == [CAM]
    ds = LeRobotDataset("local/toy_video_tag", root=out)
    f = ds.meta.features
    assert f[naming.erased_key(CAM)]["dtype"] == "video" and f[naming.background_key(CAM)]["dtype"] == "video"
    assert f[naming.target_mask_key(CAM)]["dtype"] == "image"
    assert naming.erased_key("observation.images.wrist") not in f
    item = ds[3]
    assert item[naming.erased_key(CAM)].shape == item[CAM].shape == item["observation.images.wrist"].shape


def test_every_episode_dropped_still_writes_a_report(scripted, toy_source, tmp_path):
    out = tmp_path / "out"
    report = run(config(toy_source, out), synthesizer=Counting(scripted, drop={0, 1, 2}))
    assert report["summary"]["kept"] == 0 and report["summary"]["dropped"] == 3
    assert json.loads((out / REPORT_NAME).read_text())["summary"]["dropped"] == 3


def test_two_runs_never_share_a_work_dir(scripted, toy_source, tmp_path):
    from lerobot_tag.synthesis.runner import WorkDir

    cfg = config(toy_source, tmp_path / "out")
    holder = WorkDir(cfg.work_dir)
    holder.lock()
    try:
        with pytest.raises(RuntimeError, match="another lerobot-tag-synthesize run"):
            run(cfg, synthesizer=Counting(scripted))
    finally:
        holder.unlock()
    run(cfg, synthesizer=Counting(scripted))  # free again
