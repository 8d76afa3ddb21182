"""``--masks=dataset``: the erased stream from the source's ``_target_mask`` stream, on tag_clutter episodes
recorded by lerobot-tag-record (masks in the frame store, or as a feature), through the real CLI and through
the local executor; no model is loaded."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming
from lerobot_tag.datasets import episode_io
from lerobot_tag.datasets.frame_store import FrameStore
from lerobot_tag.synthesis import cli
from lerobot_tag.synthesis import masks as mask_ops
from lerobot_tag.synthesis.config import DatasetSpec, OutputSpec, SynthesizeConfig
from lerobot_tag.synthesis.inpaint import make_inpainter
from lerobot_tag.synthesis.pipeline import CounterfactualSynthesizer
from lerobot_tag.synthesis.runner import REPORT_NAME, run
from lerobot_tag.synthesis.verify import AcceptAllVerifier

CAM = naming.camera_key("front")
MASK, ERASED = naming.target_mask_key(CAM), naming.erased_key(CAM)
# Hub ids that cannot load offline: a run that loaded any model would fail.
NO_MODELS = ["--models.vlm=none/vlm", "--models.detector=none/detector", "--models.tracker=none/tracker"]


def record_masks(root: Path, storage: str) -> Path:
    """Two 32x32 reach episodes with only the front camera's target mask recorded beside the cameras."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from lerobot_tag.envs.configs import TagClutterEnvConfig
    from lerobot_tag.envs.record import RecordConfig, record

    env = TagClutterEnvConfig(task="reach", image_size=32, target_mask=True, stream_cameras=["front"])
    record(
        RecordConfig(
            env=env,
            root=str(root),
            repo_id=f"local/{root.name}",
            num_episodes=2,
            counterfactual=False,
            stream_storage=storage,
        )
    )
    return root


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    base = tmp_path_factory.mktemp("tag_clutter")
    return {
        "sidecar": record_masks(base / "masks_store", "sidecar"),
        "image": record_masks(base / "masks_feature", "image"),
    }


def source_masks_and_frames(root: Path) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per episode: the recorded masks (the recorder's own frame store or feature) and the decoded frames."""
    ds = episode_io.open_source(f"local/{root.name}", str(root))
    masks, frames = [], []
    for ep in range(ds.meta.total_episodes):
        items = episode_io.read_episode(ds, ep)
        frames.append(episode_io.camera_frames(items, CAM))
        if MASK in ds.meta.features:
            masks.append(np.stack([mask_ops.from_mask_image(episode_io.to_uint8_hwc(it[MASK])) for it in items]))
        else:
            idx = list(episode_io.episode_range(ds, ep))
            png = FrameStore(root).read(MASK, [ep] * len(idx), idx)
            masks.append(np.stack([mask_ops.from_mask_image(m) for m in png.numpy()]))
    return masks, frames


def test_cli_erases_with_the_datasets_masks(recorded, tmp_path):
    src, out = recorded["sidecar"], tmp_path / "out"
    exe = Path(sys.executable).with_name("lerobot-tag-synthesize")
    proc = subprocess.run(
        [
            str(exe),
            f"--dataset.repo_id=local/{src.name}",
            f"--dataset.root={src}",
            f"--output.root={out}",
            "--cameras=front",
            "--masks=dataset",
            "--streams=erased",
            "--verify.enabled=false",
            "--output.stream_storage=sidecar",
            *NO_MODELS,
        ],
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    report = json.loads((out / REPORT_NAME).read_text())
    assert report["summary"]["kept"] == 2 and set(report["stage_fps"]) == {"inpaint"}
    for ep in report["episodes"]:
        (stream,) = ep["streams"]
        assert stream["mask_source"] == "dataset" and len(stream["attempts"]) == 1
        assert stream["attempts"][0]["threshold"] is None and stream["attempts"][0]["outcome"] == "accepted"

    masks, frames = source_masks_and_frames(src)
    ds = LeRobotDataset(f"local/{src.name}_tag", root=out)
    store = FrameStore(out)
    assert sorted(store.shapes) == [ERASED, MASK]
    inpainted_somewhere = False
    for ep in range(2):
        idx = list(episode_io.episode_range(ds, ep))
        got_mask = np.stack([mask_ops.from_mask_image(m) for m in store.read(MASK, [ep] * len(idx), idx).numpy()])
        dilated = mask_ops.dilate(masks[ep], 5)
        assert masks[ep].any() and np.array_equal(got_mask, dilated)  # the dataset's masks, dilated 5x5
        erased = (store.read(ERASED, [ep] * len(idx), idx) * 255).round().to(torch.uint8).permute(0, 2, 3, 1).numpy()
        assert np.array_equal(erased[~dilated], frames[ep][~dilated])  # untouched outside the dilated mask
        assert np.array_equal(erased, make_inpainter("telea").inpaint(frames[ep], dilated))  # Telea inside it
        inpainted_somewhere |= bool((erased[dilated] != frames[ep][dilated]).any())
    assert inpainted_somewhere


def test_local_executor_with_masks_from_a_feature(recorded, tmp_path, monkeypatch):
    src, out = recorded["image"], tmp_path / "out"
    saved = dict(os.environ)  # datatrove leaves DATATROVE_* variables in the process that ran a task
    monkeypatch.setattr(
        sys,
        "argv",
        [
            "lerobot-tag-synthesize",
            f"--dataset.repo_id=local/{src.name}",
            f"--dataset.root={src}",
            f"--output.root={out}",
            "--masks=dataset",
            "--streams=erased",
            "--verify.enabled=false",
            "--dilation_kernel=3",
            "--num_shards=2",
            "--executor=local",
            *NO_MODELS,
        ],
    )
    try:
        cli.main()
    finally:
        os.environ.clear()
        os.environ.update(saved)
    masks, frames = source_masks_and_frames(src)
    ds = LeRobotDataset(f"local/{src.name}_tag", root=out)
    assert ds.meta.total_episodes == 2 and ds.meta.features[MASK]["dtype"] == "image"
    for ep in range(2):
        idx = episode_io.episode_range(ds, ep)
        got = np.stack([mask_ops.from_mask_image(ds[i][MASK].numpy()) for i in idx])
        assert np.array_equal(got, mask_ops.dilate(masks[ep], 3))
    report = json.loads((out / REPORT_NAME).read_text())
    assert [e["streams"][0]["mask_source"] for e in report["episodes"]] == ["dataset", "dataset"]


def test_a_dataset_without_masks_names_the_fix(toy_source, tmp_path):
    cfg = SynthesizeConfig(
        dataset=DatasetSpec(repo_id="local/toy_source", root=str(toy_source)),
        output=OutputSpec(root=str(tmp_path / "o")),
        cameras="front",
        masks="dataset",
        streams="erased",
    )
    with pytest.raises(ValueError, match=r"has no observation\.images\.front_target_mask.*--env\.target_mask=true"):
        run(cfg)
    from lerobot_tag.synthesis.config import LocalExecutorConfig
    from lerobot_tag.synthesis.distributed import run_distributed

    cfg.output.root, cfg.executor = str(tmp_path / "o2"), LocalExecutorConfig()
    with pytest.raises(ValueError, match="--masks=dataset: .* has no"):
        run_distributed(cfg)  # before any shard task starts
    assert not (tmp_path / "o2.work" / "datatrove").exists()
    with pytest.raises(ValueError, match="add erased to --streams"):
        SynthesizeConfig(
            dataset=DatasetSpec(repo_id="x"), output=OutputSpec(root="o"), masks="dataset", streams="background"
        )
    with pytest.raises(ValueError, match="--masks='boxes'"):
        SynthesizeConfig(dataset=DatasetSpec(repo_id="x"), output=OutputSpec(root="o"), masks="boxes")


class NoParser:
    def describe_target(self, instruction, frames):
        raise AssertionError("parsed although nothing needs the target's description")


def test_given_masks_are_verified_once_and_parsed_only_for_the_verifier(scripted):
    frames = np.random.default_rng(0).integers(0, 255, (4, 16, 16, 3), dtype=np.uint8)
    masks = np.zeros((4, 16, 16), bool)
    masks[:, 5:8, 5:8] = True
    given = {"cam": masks}

    synth = CounterfactualSynthesizer(NoParser(), None, None, make_inpainter("telea"), AcceptAllVerifier())
    res = synth.run_episode(0, "reach the red block", {"cam": frames}, ("erased",), target_masks=given)
    assert res.report.kept and res.report.target_description == ""
    assert np.array_equal(res.masks["cam"], mask_ops.dilate(masks, 5))

    verifier = scripted.Verifier(failures=1)
    parser = scripted.Parser()
    synth = CounterfactualSynthesizer(parser, None, None, make_inpainter("telea"), verifier)
    res = synth.run_episode(0, "reach the red block", {"cam": frames}, ("erased",), target_masks=given)
    assert parser.calls == 1 and verifier.calls == 1  # one attempt: the same masks would fail again
    assert not res.report.kept and "not retried" in res.report.drop_reason
    assert res.report.streams[0].attempts[0].outcome == "verification_failed"


def test_only_the_models_the_settings_use_are_loaded(tiny_dirs, tmp_path):
    from lerobot_tag.synthesis.components import NotLoaded
    from lerobot_tag.synthesis.parse import InstructionCache, VLMTargetParser
    from lerobot_tag.synthesis.runner import build_synthesizer

    cfg = SynthesizeConfig(
        dataset=DatasetSpec(repo_id="x"),
        output=OutputSpec(root=str(tmp_path / "o")),
        masks="dataset",
        streams="erased",
        device="cpu",
    )
    cfg.models.vlm, cfg.models.detector, cfg.models.tracker = tiny_dirs["vlm"], "none/detector", "none/tracker"
    synth = build_synthesizer(cfg, InstructionCache(None))  # verification needs the VLM, nothing else
    assert isinstance(synth.parser, VLMTargetParser)
    assert isinstance(synth.detector, NotLoaded) and isinstance(synth.tracker, NotLoaded)
    with pytest.raises(RuntimeError, match="detection stage was called"):
        synth.detector.detect(None, [], 0.3)


def test_copy_source_keeps_the_source_files_and_writes_only_the_store(recorded, tmp_path):
    """--output.copy_source: the cameras are the source's files byte for byte (no second encode), the store
    holds the Telea frames under the source's indices and states, and training's reader reads them."""
    src, out = recorded["sidecar"], tmp_path / "out"
    cfg = SynthesizeConfig(
        dataset=DatasetSpec(repo_id=f"local/{src.name}", root=str(src)),
        output=OutputSpec(root=str(out), stream_storage="sidecar", copy_source=True),
        cameras="front",
        masks="dataset",
        streams="erased",
    )
    cfg.verify.enabled = False
    cfg.models.vlm, cfg.models.detector, cfg.models.tracker = "none/vlm", "none/detector", "none/tracker"
    run(cfg)

    def files(root: Path) -> dict:
        return {
            p.relative_to(root): p.read_bytes()
            for p in root.rglob("*")
            if p.is_file() and "counterfactual" not in p.relative_to(root).parts and p.name != REPORT_NAME
        }

    assert files(out) == files(src) and any(p.suffix == ".mp4" for p in files(src))
    masks, frames = source_masks_and_frames(src)
    ds = LeRobotDataset(f"local/{src.name}_tag", root=out)
    store = FrameStore(out)
    assert sorted(store.shapes) == [ERASED, MASK]
    for ep in range(2):
        idx = list(episode_io.episode_range(ds, ep))
        states = torch.stack([ds[i]["observation.state"] for i in idx])
        erased = store.read(ERASED, [ep] * len(idx), idx, states=states)  # checks the stored states too
        erased = (erased * 255).round().to(torch.uint8).permute(0, 2, 3, 1).numpy()
        assert np.array_equal(erased, make_inpainter("telea").inpaint(frames[ep], mask_ops.dilate(masks[ep], 5)))
    with pytest.raises(ValueError, match="copy_source=true .* needs --output.stream_storage=sidecar"):
        SynthesizeConfig(dataset=DatasetSpec(repo_id="x"), output=OutputSpec(root="o", copy_source=True))
