"""The recorder writes a LeRobotDataset v3 with every stream, through LeRobot's own API."""

import numpy as np
import pytest
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming
from lerobot_tag.datasets.frame_store import FrameStore
from lerobot_tag.envs.configs import TagClutterEnvConfig
from lerobot_tag.envs.record import RecordConfig, record


def _cfg(root, n, **kw):
    return RecordConfig(
        env=TagClutterEnvConfig(task="reach", num_distractors=2, image_size=48),
        root=str(root),
        repo_id="local/tag_test",
        num_episodes=n,
        **kw,
    )


def test_record_then_resume_loads_with_every_stream(tmp_path):
    root = tmp_path / "ds"
    record(_cfg(root, 2, stream_storage="image"))
    with pytest.raises(FileExistsError, match="--resume=true"):
        record(_cfg(root, 3, stream_storage="image"))
    record(_cfg(root, 3, resume=True, stream_storage="image"))

    ds = LeRobotDataset("local/tag_test", root=root)
    assert ds.num_episodes == 3
    assert ds.fps == 25
    cams = ["front", "wrist"]
    streams = [naming.camera_key(c) for c in cams]
    streams += [naming.stream_key(naming.camera_key(c), s) for c in cams for s in naming.Stream]
    for key in streams:
        assert key in ds.meta.features, key
        assert key in ds.meta.stats, key
    for c in cams:
        assert ds.meta.features[naming.target_mask_key(naming.camera_key(c))]["dtype"] == "image"
        # With --stream_storage=image the counterfactual streams are PNG features, cameras video.
        assert ds.meta.features[naming.erased_key(naming.camera_key(c))]["dtype"] == "image"
        assert ds.meta.features[naming.background_key(naming.camera_key(c))]["dtype"] == "image"
        assert naming.camera_key(c) in ds.meta.video_keys
    with pytest.raises(ValueError, match="--stream_storage"):
        record(_cfg(root, 4, resume=True, stream_storage="video"))  # would mix storages
    frame = ds[0]
    for key in streams:
        assert frame[key].shape == (3, 48, 48), key
    assert frame["task"].startswith("go to the ")
    assert frame["action"].shape == (4,) and frame["observation.state"].shape == (4,)
    mask = frame[naming.target_mask_key("observation.images.front")]
    assert set(torch.unique(mask).tolist()) <= {0.0, 1.0}
    # Episodes come from distinct seeds: resuming did not repeat the first ones.
    tasks = [ds[int(i)]["task"] for i in ds.meta.episodes["dataset_from_index"]]
    starts = [ds[int(i)]["observation.state"].numpy() for i in ds.meta.episodes["dataset_from_index"]]
    assert len({tuple(np.round(s, 5)) for s in starts}) == 3, tasks


def test_sidecar_store_holds_the_frames_the_features_would(tmp_path):
    """The default storage keeps the streams out of LeRobot's features, in the frame store, keyed so
    that every (episode, index) of the dataset reads back exactly the frame an image feature holds,
    across a resumed recording too."""
    features_root, store_root = tmp_path / "features", tmp_path / "store"
    record(_cfg(features_root, 3, stream_storage="image"))
    record(_cfg(store_root, 2))
    record(_cfg(store_root, 3, resume=True))
    with pytest.raises(ValueError, match="--stream_storage"):
        record(_cfg(store_root, 4, resume=True, stream_storage="image"))  # would mix storages

    ref = LeRobotDataset("local/tag_test", root=features_root)
    ds = LeRobotDataset("local/tag_test", root=store_root)
    assert not any(naming.is_counterfactual_key(k) for k in ds.meta.features)
    store = FrameStore(store_root)
    keys = [naming.stream_key(naming.camera_key(c), s) for c in ("front", "wrist") for s in naming.Stream]
    assert sorted(store.shapes) == sorted(keys) and store.shapes[keys[0]] == [48, 48, 3]
    episodes = ds.hf_dataset["episode_index"][:]
    assert ds.num_frames == ref.num_frames and ds.num_episodes == 3
    for key in keys:
        expected = torch.stack([ref[i][key] for i in range(ref.num_frames)])
        got = store.read(
            key,
            [int(e) for e in episodes],
            list(range(ds.num_frames)),
            states=torch.stack(ds.hf_dataset["observation.state"][:]),
        )
        assert torch.equal(got, expected), key
    with pytest.raises(ValueError, match="different state"):
        store.read(keys[0], [0], [0], states=torch.full((1, 4), 9.0))
    with pytest.raises(ValueError, match="Record or synthesize the streams again"):
        store.read(keys[0], [0], [ds.num_frames - 1])  # an index of another episode


def test_bad_record_config_names_the_fix(tmp_path):
    with pytest.raises(ValueError, match="num_episodes"):
        _cfg(tmp_path, 0)
    with pytest.raises(ValueError, match="use --stream_storage with one of"):
        _cfg(tmp_path, 1, stream_storage="png")
    with pytest.raises(FileNotFoundError, match="drop --resume"):
        record(_cfg(tmp_path / "missing", 1, resume=True))


def test_record_only_the_streams_asked_for(tmp_path):
    env = TagClutterEnvConfig(task="reach", num_distractors=1, image_size=32, erased=True, stream_cameras=["front"])
    cfg = RecordConfig(
        env=env,
        root=str(tmp_path / "ds"),
        repo_id="local/t",
        num_episodes=1,
        counterfactual=False,
        stream_storage="video",
    )
    record(cfg)
    ds = LeRobotDataset("local/t", root=tmp_path / "ds")
    images = sorted(k for k in ds.meta.features if k.startswith("observation.images."))
    assert images == [
        "observation.images.front",
        "observation.images.front_erased",
        "observation.images.wrist",
    ]
    assert sorted(ds.meta.video_keys) == images
    assert ds[0]["observation.images.front_erased"].shape == (3, 32, 32)


def test_which_streams_the_recorder_records():
    """Unset --counterfactual: every stream, or exactly those named by --env.<stream>=true."""

    def streams(**kw):
        env = {k: kw.pop(k) for k in ("erased", "background", "target_mask") if k in kw}
        cfg = RecordConfig(env=TagClutterEnvConfig(task="reach", stream_cameras=["front"], **env), **kw)
        return sorted(k for k in cfg.env.pixel_keys if "_" in k)

    every = ["front_background", "front_erased", "front_target_mask"]
    assert streams() == every
    assert streams(erased=True, background=True) == ["front_background", "front_erased"]
    assert streams(erased=True) == ["front_erased"]
    assert streams(counterfactual=True, erased=True) == every
    assert streams(counterfactual=False) == []


def test_the_recorder_says_where_it_wrote_and_how_to_train_on_it(tmp_path):
    from lerobot_tag.envs.record import summary

    cfg = _cfg(tmp_path / "ds", 1)
    text = summary(cfg, record(cfg))
    assert f"--dataset.repo_id=local/tag_test --dataset.root={tmp_path / 'ds'}" in text
    assert "front_erased" in text and "frame store" in text


def _write_faststart_mp4(path):
    """A tiny mp4 muxed as LeRobot muxes its videos (``movflags=faststart``), after LeRobot's
    ``av.logging.restore_default_callback()``: ffmpeg prints "moving the moov atom" itself, at info level."""
    import av

    av.logging.restore_default_callback()
    with av.open(str(path), "w", options={"movflags": "faststart"}) as container:
        stream = container.add_stream("mpeg4", rate=25)
        stream.width = stream.height = 32
        stream.pix_fmt = "yuv420p"
        frame = av.VideoFrame.from_ndarray(np.zeros((32, 32, 3), np.uint8), format="rgb24")
        for packet in [*stream.encode(frame), *stream.encode()]:
            container.mux(packet)


def test_quiet_output_sends_all_but_the_bar_to_the_log_and_restores_the_noise_sources(tmp_path, capfd):
    import os

    import av
    from datasets.utils import are_progress_bars_disabled

    from lerobot_tag.envs.record import quiet_output

    log = tmp_path / "logs" / "ds.record.log"
    assert not are_progress_bars_disabled()
    try:
        with quiet_output(log) as terminal:
            assert are_progress_bars_disabled()  # datasets' Map bar of every saved episode
            os.write(1, b"C-level stdout\n")
            os.write(2, b"C-level stderr\n")
            _write_faststart_mp4(tmp_path / "a.mp4")
            terminal.write("the bar\n")
        out, err = capfd.readouterr()
        assert (out, err) == ("", "the bar\n")
        text = log.read_text()
        assert text.startswith("== ") and "C-level stdout\nC-level stderr\n" in text
        assert "moov" not in text  # libav's info messages are off for the run, its warnings would be logged
        assert not are_progress_bars_disabled()
        _write_faststart_mp4(tmp_path / "b.mp4")  # after the run: libav's level is back to its default, info
        assert "moving the moov atom" in capfd.readouterr().err
    finally:
        av.logging.set_level(None)  # PyAV's own default: no libav logging at all


def test_the_recorder_cli_shows_one_progress_bar_and_logs_the_rest(tmp_path):
    """The real command on three tiny episodes: LeRobot's per-episode datasets Map bar and ffmpeg's two "moov atom"
    lines (one per camera video, from the second episode on) do not reach the terminal."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = tmp_path / "data" / "reach"
    cmd = [
        str(Path(sys.executable).parent / "lerobot-tag-record"),
        "--env.task=reach",
        "--env.num_distractors=1",
        "--env.image_size=32",
        "--num_episodes=3",
        f"--root={root}",
        "--repo_id=local/t",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    log = tmp_path / "data" / "reach.record.log"
    lines = [line.strip() for line in proc.stderr.replace("\r", "\n").splitlines() if line.strip()]
    assert lines[0] == f"lerobot-tag-record: messages (LeRobot, PyAV / ffmpeg, Python) go to {log}"
    assert lines[1:] and all(line.startswith("recording reach: ") for line in lines[1:]), lines
    assert lines[-1].startswith("recording reach: 100%") and "3/3" in lines[-1]
    out = proc.stdout.splitlines()
    assert len(out) == 2 and out[0].startswith(f"dataset local/t at {root}: 3 episodes,"), out
    assert out[1].startswith("train on it with: lerobot-train")
    assert "moov" not in proc.stdout + proc.stderr + log.read_text()
    assert log.read_text().startswith("== ") and f"--root={root}" in log.read_text()
    assert LeRobotDataset("local/t", root=root).num_episodes == 3
