"""The MuJoCo scene: gymnasium-robotics' Fetch arm (its XML assets only), a table and N blocks.

Fetch's env classes break with mujoco >= 3.12, its XML does not, so we include ``robot.xml`` and
``shared.xml`` in a scene of our own and add a front camera, a wrist camera and the blocks.
Shadows and multisampling are off: they dominate software rendering and, with them on, hiding a
geom would also change pixels outside its silhouette.
"""

from __future__ import annotations

import copy
import functools
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from .tasks import CAMERAS, MAX_HALF_SIZE, TABLE_CENTER, TABLE_HALF, TABLE_TOP_Z, ZONE_HALF

ROBOT_PREFIX = "robot0:"
FRONT_CAMERA, WRIST_CAMERA = CAMERAS
# Front camera: beyond the far end of the table, looking back at the robot over the blocks.
FRONT_POS = np.array([1.8, 0.75, 1.1])
FRONT_LOOKAT = np.array([1.27, 0.75, 0.40])
FRONT_FOVY = 48.0
# Two tiny parts of the Fetch base (the e-stop button and the laser scanner) carry 15k of the
# model's 25k rendered triangles; never drawing them makes a frame about a third cheaper on a CPU.
UNDRAWN_GEOMS = ("robot0:estop_link", "robot0:laser_link")
# Gripper pointing down (Fetch's own reset orientation).
GRIPPER_QUAT = np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(2.0)


def fetch_assets_dir() -> Path:
    """gymnasium-robotics' asset folder, found without importing the package (it is slow)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError("gymnasium-robotics is required for tag_clutter: pip install gymnasium-robotics")
    path = Path(spec.origin).parent / "envs" / "assets"
    if not (path / "fetch" / "robot.xml").exists():
        raise FileNotFoundError(f"Fetch assets not found under {path}; reinstall gymnasium-robotics>=1.4")
    return path


def lookat_xyaxes(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """MuJoCo camera ``xyaxes`` for a camera at ``pos`` looking at ``target`` with world z up."""
    fwd = target - pos
    fwd /= np.linalg.norm(fwd)
    x = np.cross(fwd, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, fwd)
    return np.concatenate([x, y])


def _scene_xml(n_objects: int, with_zone: bool) -> str:
    assets = fetch_assets_dir()
    fetch = assets / "fetch"
    xy = " ".join(f"{v:.6f}" for v in lookat_xyaxes(FRONT_POS, FRONT_LOOKAT))
    objects = "\n".join(
        f"""    <body name="obj{i}" pos="{1.0 + 0.1 * i} 0.2 {TABLE_TOP_Z + MAX_HALF_SIZE}">
      <freejoint name="obj{i}:joint"/>
      <geom name="obj{i}" type="box" size="{MAX_HALF_SIZE} {MAX_HALF_SIZE} {MAX_HALF_SIZE}" mass="0.2"
            condim="4" friction="1 0.05 0.01" material="tag_block_mat"/>
    </body>"""
        for i in range(n_objects)
    )
    zone = (
        f"""    <geom name="place_zone" type="box" size="{ZONE_HALF} {ZONE_HALF} 0.0008"
          pos="{TABLE_CENTER[0]} {TABLE_CENTER[1]} {TABLE_TOP_Z + 0.0008}" contype="0" conaffinity="0"
          rgba="1 1 1 1" material="tag_zone_mat"/>"""
        if with_zone
        else ""
    )
    return f"""<mujoco model="tag_clutter">
  <compiler angle="radian" coordinate="local" meshdir="{assets}/stls/fetch" texturedir="{assets}/textures"/>
  <option timestep="0.002"><flag warmstart="enable"/></option>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <global offwidth="640" offheight="640"/>
    <map znear="0.01"/>
  </visual>
  <include file="{fetch}/shared.xml"/>
  <asset>
    <material name="tag_table_mat" specular="0" shininess="0" reflectance="0" rgba="0.55 0.40 0.28 1"/>
    <texture name="tag_table_checker" type="2d" builtin="checker" rgb1="1 1 1" rgb2="0.55 0.55 0.55"
             width="64" height="64"/>
    <material name="tag_table_checker_mat" texture="tag_table_checker" texrepeat="6 6" specular="0"
              shininess="0" reflectance="0"/>
    <material name="tag_block_mat" specular="0.1" shininess="0.2" reflectance="0"/>
    <material name="tag_zone_mat" specular="0" shininess="0" reflectance="0"/>
  </asset>
  <worldbody>
    <geom name="floor0" pos="0.8 0.75 0" size="1.5 1.5 1" type="plane" condim="3" material="floor_mat"/>
    <include file="{fetch}/robot.xml"/>
    <body name="table0" pos="{TABLE_CENTER[0]} {TABLE_CENTER[1]} {TABLE_TOP_Z / 2}">
      <geom name="table0" size="{TABLE_HALF[0]} {TABLE_HALF[1]} {TABLE_TOP_Z / 2}" type="box" mass="2000"
            material="tag_table_mat"/>
    </body>
{zone}
{objects}
    <light name="light0" directional="true" ambient="0.3 0.3 0.3" diffuse="0.7 0.7 0.7" specular="0.2 0.2 0.2"
           castshadow="false" pos="1.3 0.75 4" dir="-0.2 0 -1"/>
    <camera name="{FRONT_CAMERA}" pos="{FRONT_POS[0]} {FRONT_POS[1]} {FRONT_POS[2]}" xyaxes="{xy}"
            fovy="{FRONT_FOVY}"/>
  </worldbody>
  <actuator>
    <position ctrllimited="true" ctrlrange="0 0.05" joint="robot0:l_gripper_finger_joint" kp="30000"
              name="robot0:l_gripper_finger_joint"/>
    <position ctrllimited="true" ctrlrange="0 0.05" joint="robot0:r_gripper_finger_joint" kp="30000"
              name="robot0:r_gripper_finger_joint"/>
  </actuator>
</mujoco>
"""


@dataclass
class SceneIds:
    """Ids of what the env reads and hides, resolved once per compiled model."""

    object_geoms: np.ndarray  # (n,) geom id of each block, target = layout order
    object_bodies: np.ndarray
    object_qpos: np.ndarray  # (n,) qpos address of each free joint
    object_dofs: np.ndarray
    robot_geoms: np.ndarray  # every robot geom (hidden in the background stream)
    mocap_geoms: np.ndarray  # Fetch's semi-transparent mocap helpers, always hidden
    finger_geoms: np.ndarray  # (2,)
    finger_qpos: np.ndarray  # (2,)
    grip_site: int
    mocap_id: int
    zone_geom: int  # -1 without a zone
    table_geom: int
    floor_geom: int
    cameras: dict[str, int]


def build_model(n_objects: int, with_zone: bool) -> tuple[mujoco.MjModel, SceneIds]:
    """The scene with ``n_objects`` blocks (target and distractors) and a wrist camera: a copy of its compiled model,
    which each env edits (colours, sizes, perturbations). Compiling costs ~0.1 s, paid once per process and layout
    instead of once per env of a vector env."""
    return copy.deepcopy(_compiled(n_objects, with_zone))


@functools.cache
def _compiled(n_objects: int, with_zone: bool) -> tuple[mujoco.MjModel, SceneIds]:
    spec = mujoco.MjSpec.from_string(_scene_xml(n_objects, with_zone))
    gripper = spec.body(f"{ROBOT_PREFIX}gripper_link")
    # Gripper frame: +x points out of the fingers (down at reset), -z points away from the robot.
    # The camera sits on the robot side of the palm, looking down past the fingers at the table.
    look = np.array([1.0, 0.0, 0.4])
    look /= np.linalg.norm(look)
    cam_z = -look
    cam_x = np.array([0.0, 1.0, 0.0])
    cam_y = np.cross(cam_z, cam_x)
    cam = gripper.add_camera()
    cam.name = WRIST_CAMERA
    cam.pos = [-0.05, 0.0, -0.08]
    cam.fovy = 75.0
    cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    cam.alt.xyaxes = np.concatenate([cam_x, cam_y])
    model = spec.compile()

    def gid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    geom_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(model.ngeom)]
    robot_bodies = {
        b
        for b in range(model.nbody)
        if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "").startswith(ROBOT_PREFIX)
    }
    mocap_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{ROBOT_PREFIX}mocap")
    robot_geoms = [i for i in range(model.ngeom) if model.geom_bodyid[i] in robot_bodies]
    mocap_geoms = [i for i in robot_geoms if model.geom_bodyid[i] == mocap_body]
    joints = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"obj{i}:joint") for i in range(n_objects)]
    fingers = [f"{ROBOT_PREFIX}{s}_gripper_finger_link" for s in ("l", "r")]
    finger_joints = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{ROBOT_PREFIX}{s}_gripper_finger_joint")
        for s in ("l", "r")
    ]
    ids = SceneIds(
        object_geoms=np.array([gid(f"obj{i}") for i in range(n_objects)]),
        object_bodies=np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obj{i}") for i in range(n_objects)]
        ),
        object_qpos=np.array([model.jnt_qposadr[j] for j in joints]),
        object_dofs=np.array([model.jnt_dofadr[j] for j in joints]),
        robot_geoms=np.array(robot_geoms),
        mocap_geoms=np.array(mocap_geoms),
        finger_geoms=np.array([geom_names.index(f) for f in fingers]),
        finger_qpos=np.array([model.jnt_qposadr[j] for j in finger_joints]),
        grip_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{ROBOT_PREFIX}grip"),
        mocap_id=int(model.body_mocapid[mocap_body]),
        zone_geom=gid("place_zone") if with_zone else -1,
        table_geom=gid("table0"),
        floor_geom=gid("floor0"),
        cameras={c: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, c) for c in CAMERAS},
    )
    model.geom_rgba[ids.mocap_geoms, 3] = 0.0
    model.geom_rgba[[gid(n) for n in UNDRAWN_GEOMS], 3] = 0.0
    # The mocap weld must hold the gripper at the mocap pose itself, not at the offset MuJoCo
    # computes from the compile-time pose (gymnasium-robotics' reset_mocap_welds does the same).
    for e in range(model.neq):
        if model.eq_type[e] == int(mujoco.mjtEq.mjEQ_WELD):
            model.eq_data[e, 3:10] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    return model, ids


def set_box_half_size(model: mujoco.MjModel, geom: int, half: float) -> None:
    """Resize a cube geom in place (size, bounding sphere and box used by collision broadphase)."""
    model.geom_size[geom] = half
    model.geom_rbound[geom] = half * np.sqrt(3.0)
    model.geom_aabb[geom] = [0.0, 0.0, 0.0, half, half, half]
