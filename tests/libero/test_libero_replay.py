"""lerobot-tag-libero-replay on a LIBERO file made here the way LIBERO's create_dataset.py writes one (libero_spatial
task 0, whose cabinet and stove poses LIBERO draws at each reset; each demo recorded after its own reset, with that
scene's model_file; robosuite's camera images after each action): every valid demo is kept, the dataset loads in
LeRobot, its frames are the file's, the erased stream differs from the camera only at the target (and the stove
base's reflection), demos whose images or states do not fit are dropped with the reason, and a rerun redoes
nothing."""

import json
import os
import subprocess
import sys
from pathlib import Path

import draccus
import numpy as np
import pytest
from scipy.ndimage import binary_dilation

pytest.importorskip("libero.libero")
h5py = pytest.importorskip("h5py")

from stream_checks import SQUARE, mirror_pixels  # noqa: E402

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

from lerobot_tag.datasets.frame_store import FrameStore  # noqa: E402
from lerobot_tag.envs.libero import replay_cli  # noqa: E402
from lerobot_tag.envs.libero.replay import psnr  # noqa: E402
from lerobot_tag.envs.libero.replay_cli import LiberoReplayConfig, replay  # noqa: E402

SUITE, SIZE, STEPS = "libero_spatial", 64, 8
TASK = "pick up the black bowl between the plate and the ramekin and place it on the plate"
CAMERAS = {"agentview_rgb": "image", "eye_in_hand_rgb": "image2"}
PERTURBED_STEP = 3  # demo_3 is demo_0 with this action's x changed by 0.05


def record_demo(env, rng, seed: int) -> dict:
    """One demonstration as LIBERO's create_dataset.py stores it, after its own reset.

    LeRobot's reset at ``seed`` draws the fixture poses (into the model) and sets an init state with 10 settle
    steps; its scene is saved as the demo's ``model_file``. As create_dataset.py does, the sim is then rebuilt
    from that XML (``reset_from_xml_string``: a fresh MjData) and set to the reset's state, and the demo is
    recorded from there: the state before each action, the camera images env.step returns. The robot's
    controller goes on from that state (the gripper keeps its command; the arm controller reads the pose).
    """
    env.reset(seed=seed)  # states[0] is mid-motion, after the settle steps
    lib = env._env
    xml, start = lib.env.sim.model.get_xml(), lib.env.sim.get_state().flatten()
    lib.reset_from_xml_string(xml)
    lib.set_init_state(start)
    for robot in lib.env.robots:
        robot.controller.use_delta = True  # LeRobot's relative control, as its reset sets it
        robot.controller.update(force=True)
    sim = lib.env.sim
    model = sim.model
    fixtures = {n: model.body_pos[model.body_name2id(f.root_body)].copy() for n, f in lib.env.fixtures_dict.items()}
    mirror = mirror_pixels(env._scene, "agentview")
    actions = np.clip(
        np.array([0.5, 0.3, -0.4, 0.05, -0.05, 0.05, -1.0])
        + rng.normal(0, 0.2, (STEPS, 7)) * [1, 1, 1, 0.2, 0.2, 0.2, 0],
        -1,
        1,
    )
    actions[STEPS // 2 :, 6] = 1.0  # close the gripper half-way
    out = {"states": [], "actions": actions, "agentview_rgb": [], "eye_in_hand_rgb": [], "ee": [], "grip": []}
    out |= {"model_file": xml, "fixtures": fixtures, "mirror": mirror}
    for action in actions:
        out["states"].append(sim.get_state().flatten())
        obs, *_ = env.step(action)
        out["agentview_rgb"].append(obs["pixels"]["image"])
        out["eye_in_hand_rgb"].append(obs["pixels"]["image2"])
        out["ee"].append(np.concatenate([obs["robot_state"]["eef"]["pos"], obs["robot_state"]["eef"]["quat"]]))
        out["grip"].append(obs["robot_state"]["gripper"]["qpos"])
    return out


def write_libero_file(path: Path, demos: list[dict], bddl: str) -> None:
    from robosuite import macros

    with h5py.File(path, "w") as f:
        grp = f.create_group("data")
        grp.attrs["env_name"] = "Libero_Tabletop_Manipulation"
        grp.attrs["problem_info"] = json.dumps(
            {"problem_name": "libero_tabletop_manipulation", "language_instruction": TASK}
        )
        grp.attrs["macros_image_convention"] = macros.IMAGE_CONVENTION
        grp.attrs["bddl_file_name"] = bddl
        grp.attrs["env_args"] = json.dumps(
            {
                "type": 1,
                "bddl_file": bddl,
                "env_kwargs": {"control_freq": 20, "camera_heights": SIZE, "camera_widths": SIZE},
            }
        )
        for i, d in enumerate(demos):
            g = grp.create_group(f"demo_{i}")
            obs = g.create_group("obs")
            for key in CAMERAS:
                obs.create_dataset(key, data=np.stack(d[key]))
            obs.create_dataset("ee_states", data=np.stack(d["ee"]))
            obs.create_dataset("gripper_states", data=np.stack(d["grip"]))
            g.create_dataset("actions", data=d["actions"])
            g.create_dataset("states", data=np.stack(d["states"]))
            g.attrs["num_samples"] = len(d["actions"])
            g.attrs["init_state"] = d["states"][0]
            g.attrs["model_file"] = d["model_file"]
        grp.attrs["num_demos"] = len(demos)


def as_recorded_elsewhere(xml: str) -> str:
    """The model_file as another machine writes it: robosuite's and LIBERO's asset paths are that machine's."""
    import robosuite
    from libero.libero import get_libero_path

    here = {str(Path(robosuite.__file__).parent): "/home/someone/robosuite/robosuite"}
    here[str(Path(get_libero_path("assets")))] = "/home/someone/LIBERO/libero/libero/assets"
    for local, remote in here.items():
        xml = xml.replace(f'"{local}/', f'"{remote}/')
    return xml


@pytest.fixture(scope="module")
def libero_file(tmp_path_factory):
    """demo_0 and demo_1 recorded after resets at seeds 0 and 1 (other fixture poses; demo_1's model_file with
    another machine's asset paths); demo_2 is demo_1 with the xyz of its actions flipped (its images no longer
    fit); demo_3 is demo_0 with one action changed by 0.05 (its images still fit, its states do not)."""
    from lerobot.envs.libero import _get_suite

    from lerobot_tag.envs.libero.env import TagLiberoEnv

    suite = _get_suite(SUITE)
    env = TagLiberoEnv(suite, 0, SUITE, observation_height=SIZE, observation_width=SIZE, obs_type="pixels_agent_pos")
    rng = np.random.default_rng(0)
    try:
        demos = [record_demo(env, rng, seed=0), record_demo(env, rng, seed=1)]
    finally:
        env.close()
    demos[1]["model_file"] = as_recorded_elsewhere(demos[1]["model_file"])
    bad = {**demos[1], "actions": demos[1]["actions"] * [-1, -1, -1, 1, 1, 1, 1]}
    perturbed = {**demos[0], "actions": demos[0]["actions"].copy()}
    perturbed["actions"][PERTURBED_STEP, 0] += 0.05
    path = tmp_path_factory.mktemp("libero") / "pick_up_the_black_bowl_demo.hdf5"
    write_libero_file(path, [*demos, bad, perturbed], f"chiliocosm/bddl_files/{SUITE}/{suite.tasks[0].bddl_file}")
    return path, demos


def args(path, root, *extra):
    return [
        f"--hdf5={path}",
        f"--root={root}",
        "--repo_id=local/replay_test",
        "--env.target_mask=true",
        "--env.background=true",
        *extra,
    ]


@pytest.fixture(scope="module")
def replayed(libero_file, tmp_path_factory):
    """A first run cut off after demo_0, then the CLI in a subprocess finishing the rest: (root, reports)."""
    path, _ = libero_file
    root = tmp_path_factory.mktemp("out") / "ds"
    calls = {"n": 0}
    real = replay_cli.lerobot_frames

    def cut_off(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*a, **k)

    replay_cli.lerobot_frames = cut_off
    try:
        with pytest.raises(KeyboardInterrupt):
            replay(draccus.parse(LiberoReplayConfig, args=args(path, root)))
    finally:
        replay_cli.lerobot_frames = real
    first = json.loads((root / "meta" / replay_cli.REPORT_FILE).read_text())
    episode0 = sorted((root / "counterfactual").rglob("*.arrow"))
    mtimes = {p: p.stat().st_mtime_ns for p in episode0}
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [sys.executable, "-m", "lerobot_tag.envs.libero.replay_cli", *args(path, root)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    second = json.loads((root / "meta" / replay_cli.REPORT_FILE).read_text())
    return root, first, second, mtimes, proc.stdout + proc.stderr


@pytest.mark.slow
def test_interrupted_run_keeps_its_finished_demo_and_the_rerun_redoes_none(replayed, libero_file, monkeypatch):
    root, first, second, mtimes, _ = replayed
    assert [e["demo"] for e in first["kept"]] == ["demo_0"] and first["dropped"] == []
    assert all(p.stat().st_mtime_ns == t for p, t in mtimes.items())  # demo_0's streams were not rewritten
    assert [(e["demo"], e["episode_index"]) for e in second["kept"]] == [("demo_0", 0), ("demo_1", 1)]
    # a third run finds everything done: it builds no env and writes no episode
    import lerobot_tag.envs.libero.replay as engine

    monkeypatch.setattr(engine, "DemoReplayer", lambda *a, **k: pytest.fail("a finished replay built an env"))
    third = replay(draccus.parse(LiberoReplayConfig, args=args(libero_file[0], root)))
    assert third["kept"] == second["kept"] and LeRobotDataset("local/replay_test", root=root).meta.total_episodes == 2


@pytest.mark.slow
def test_demos_recorded_after_other_resets_are_all_kept(replayed, libero_file):
    """Each demo's scene comes from its model_file: demo_1's cabinet and stove stand elsewhere than demo_0's (and
    than the replay env's own reset), and it replays as exactly as demo_0."""
    _, _, report, _, _ = replayed
    _, demos = libero_file
    moved = {n: float(np.abs(demos[0]["fixtures"][n] - demos[1]["fixtures"][n]).max()) for n in demos[0]["fixtures"]}
    assert set(moved) == {"wooden_cabinet_1", "flat_stove_1"} and min(moved.values()) > 1e-3, moved
    assert [e["demo"] for e in report["kept"]] == ["demo_0", "demo_1"]
    for name in ("demo_0", "demo_1"):
        entry = report["episodes"][name]
        assert entry["model_file"] and entry["max_state_error"] < 1e-9, entry  # measured: 0
    assert report["state_error"] == {
        "demos": 2,
        "max": max(report["episodes"][n]["max_state_error"] for n in ("demo_0", "demo_1")),
    }
    # the kept demos replay LIBERO's images exactly (same software: robosuite's sensor, same physics state)
    assert report["psnr"]["image"]["identical"] == report["psnr"]["image"]["frames"] == 2 * STEPS
    assert report["software"]["h5py"] and len(report["settings"]["input_sha256"]) == 64


@pytest.mark.slow
def test_demos_that_diverge_are_dropped_with_the_reason(replayed):
    """demo_2's images do not fit after its first action. demo_3's images still fit after its changed action, but
    its state leaves the recorded one: the state check drops it, naming its error and the flag."""
    _, _, report, _, output = replayed
    bad, perturbed = report["dropped"]
    assert (bad["demo"], bad["index"], bad["first_diverging_step"], bad["check"]) == ("demo_2", 2, 0, "image")
    assert bad["psnr"] < report["settings"]["min_psnr"]
    assert (perturbed["demo"], perturbed["first_diverging_step"], perturbed["check"]) == (
        "demo_3",
        PERTURBED_STEP,
        "state",
    )
    threshold = report["settings"]["max_state_error"]
    assert threshold == LiberoReplayConfig.max_state_error and perturbed["state_error"] > 10 * threshold
    psnr_before = report["episodes"]["demo_3"]["psnr"]
    assert all(p["min"] is None or p["min"] > report["settings"]["min_psnr"] for p in psnr_before.values())
    message = (
        f"demo_3 (step {PERTURBED_STEP}: state error {perturbed['state_error']:.3g} > --max_state_error={threshold:g})"
    )
    assert "2 of 4 demonstrations kept; dropped: demo_2 (step 0: " in output and message in output, output[-2000:]
    assert f"dropped demo_3: step {PERTURBED_STEP}: state error" in output  # logged when it happens


@pytest.mark.slow
def test_dataset_has_lerobots_libero_features_and_the_files_frames(replayed, libero_file):
    root, _, report, *_ = replayed
    _, demos = libero_file
    ds = LeRobotDataset("local/replay_test", root=root, return_uint8=True)
    assert ds.meta.fps == 20 and ds.meta.total_frames == 2 * STEPS
    assert {"observation.images.image", "observation.images.image2", "observation.state", "action"} <= set(
        ds.meta.features
    )
    assert ds.meta.features["observation.state"]["shape"] == (8,)
    for ep, demo in enumerate(demos):
        rows = [ds[i] for i in range(ep * STEPS, (ep + 1) * STEPS)]
        assert rows[0]["task"] == report["task"] == TASK
        np.testing.assert_allclose(np.stack([r["action"].numpy() for r in rows]), demo["actions"], atol=1e-6)
        for key, cam in CAMERAS.items():
            # row k is what the robot saw before action k: the file's image after action k - 1, turned 180 degrees
            for k in range(1, STEPS):
                stored = rows[k][f"observation.images.{cam}"].permute(1, 2, 0).numpy()
                assert psnr(stored, demo[key][k - 1][::-1, ::-1]) > 30, (ep, cam, k)  # AV1 video


@pytest.mark.slow
def test_erased_stream_differs_from_the_camera_only_at_the_target(replayed, libero_file):
    root, *_ = replayed
    _, demos = libero_file
    store = FrameStore(root)
    for ep, demo in enumerate(demos):
        idx = list(range(ep * STEPS + 1, (ep + 1) * STEPS))
        erased = (store.read("observation.images.image_erased", [ep] * len(idx), idx) * 255).round().byte()
        mask = store.read("observation.images.image_target_mask", [ep] * len(idx), idx)
        background = store.read("observation.images.image_background", [ep] * len(idx), idx)
        assert (background == background[:1]).all()  # a fixed camera's background: once per episode
        for n, k in enumerate(range(1, STEPS)):
            camera = demo["agentview_rgb"][k - 1][::-1, ::-1]  # the exact (PNG-free) camera frame of row k
            diff = np.any(erased[n].permute(1, 2, 0).numpy() != camera, axis=-1)
            target = mask[n, 0].numpy() > 0.5
            assert target.sum() > 5 and diff.sum() > 5
            # the target, and where the stove base may mirror it, each give or take a pixel
            may_differ = binary_dilation(target, SQUARE) | binary_dilation(demo["mirror"][::-1, ::-1], SQUARE)
            assert not (diff & ~may_differ).any(), (ep, k)
            assert (diff & target).sum() >= 0.8 * target.sum()


def test_bad_input_names_the_problem_and_the_fix(tmp_path, libero_file):
    with pytest.raises(FileNotFoundError, match="no such file"):
        replay(LiberoReplayConfig(hdf5=str(tmp_path / "missing.hdf5"), root=str(tmp_path / "a")))
    with h5py.File(tmp_path / "flat.hdf5", "w") as f:
        f.create_dataset("actions", data=np.zeros((3, 7)))
    with pytest.raises(ValueError, match="no 'data' group"):
        replay(LiberoReplayConfig(hdf5=str(tmp_path / "flat.hdf5"), root=str(tmp_path / "b")))
    with pytest.raises(ValueError, match="task mismatch.*Drop --task_id"):
        replay(LiberoReplayConfig(hdf5=str(libero_file[0]), suite=SUITE, task_id=1, root=str(tmp_path / "c")))
    with pytest.raises(ValueError, match="exactly one input"):
        LiberoReplayConfig()


def test_model_file_is_read_per_demo_and_its_assets_found_here(tmp_path):
    """A demo's model_file comes with it (None where the file has none); its asset paths from another machine
    are found under this installation's folders, and an asset found nowhere is named."""
    from lerobot_tag.envs.libero.demos import LiberoDemoFile, local_model_xml

    path = tmp_path / "two.hdf5"
    xml = '<mujoco><asset><mesh name="m" file="/elsewhere/robosuite/models/assets/arm.stl"/></asset></mujoco>'
    with h5py.File(path, "w") as f:
        for i, model in enumerate([xml, None]):
            g = f.create_group(f"data/demo_{i}")
            g.create_dataset("states", data=np.zeros((2, 5)))
            g.create_dataset("actions", data=np.zeros((2, 7)))
            g.create_dataset("obs/agentview_rgb", data=np.zeros((2, 4, 4, 3), np.uint8))
            if model is not None:
                g.attrs["model_file"] = model
    demos = LiberoDemoFile(path)
    try:
        with_model, without = (demos.read(n, demos.image_convention) for n in demos.demo_names)
    finally:
        demos.close()
    assert with_model.model_file == xml and without.model_file is None

    installed = tmp_path / "site" / "robosuite"
    (installed / "models" / "assets").mkdir(parents=True)
    (installed / "models" / "assets" / "arm.stl").write_text("solid")
    roots = {"robosuite": installed, "assets": tmp_path / "libero_assets"}
    assert f'file="{installed}/models/assets/arm.stl"' in local_model_xml(xml, "demo_0", roots)
    missing = xml.replace("arm.stl", "leg.stl")
    with pytest.raises(FileNotFoundError, match=r"demo_0's model_file names 1 asset.*/elsewhere/robosuite/.*leg\.stl"):
        local_model_xml(missing, "demo_0", roots)
