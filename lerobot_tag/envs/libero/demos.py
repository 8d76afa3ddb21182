"""LIBERO demonstrations in LIBERO's own HDF5 layout, as its ``scripts/create_dataset.py`` writes them.

    data.attrs            problem_info (JSON: problem_name, language_instruction), env_args (JSON: env_kwargs
                          with control_freq, camera sizes), bddl_file_name, macros_image_convention, num_demos
    data/demo_<i>/states  (T, 1 + nq + nv) MuJoCo's flattened state (time, qpos, qvel) before action i
    data/demo_<i>/actions (T, 7)
    data/demo_<i>/obs/agentview_rgb, obs/eye_in_hand_rgb
                          (T, H, W, 3) uint8: robosuite's camera images returned by ``env.step(actions[i])``,
                          in the ``macros_image_convention`` orientation
    data/demo_<i>.attrs   model_file: the MJCF of the scene the demo was recorded in (``sim.model.get_xml()``).
                          LIBERO draws the fixtures' poses (cabinet, stove) at each reset into the model, not
                          into the MuJoCo state, so only this XML restores them; its asset paths are those of the
                          recording machine (:func:`local_model_xml` maps them to this installation)

h5py is imported only when a file is opened (``pip install -e ".[libero]"``).
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# obs key in LIBERO's file -> robosuite's camera observation name (what LeRobot's camera_name lists)
HDF5_CAMERAS = {"agentview_rgb": "agentview_image", "eye_in_hand_rgb": "robot0_eye_in_hand_image"}
SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")
_DEMO = re.compile(r"demo_(\d+)$")


@dataclass
class Demo:
    name: str  # demo_<i>
    index: int
    states: np.ndarray  # (T, 1 + nq + nv)
    actions: np.ndarray  # (T, 7)
    frames: dict[str, np.ndarray]  # robosuite camera name -> (T, H, W, 3), in this process's image convention
    model_file: str | None = None  # the demo's MJCF (its fixture poses), None where the file stores none


def _h5py():
    try:
        import h5py
    except ImportError as e:
        raise ImportError(
            'Reading LIBERO demonstrations needs h5py: pip install -e ".[libero]" (or pip install h5py).'
        ) from e
    return h5py


class LiberoDemoFile:
    """A LIBERO HDF5 file, checked for the layout above when opened; demos are read one at a time."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(
                f"--hdf5={path}: no such file. Pass a LIBERO demonstration file, e.g. "
                "libero_object/pick_up_the_alphabet_soup_and_place_it_in_the_basket_demo.hdf5."
            )
        h5py = _h5py()
        try:
            self._f = h5py.File(self.path, "r")
        except OSError as e:
            raise ValueError(f"--hdf5={path} is not an HDF5 file ({e}); pass a LIBERO demonstration file.") from e
        if "data" not in self._f or not isinstance(self._f["data"], h5py.Group):
            self.close()
            raise ValueError(
                f"{path} has no 'data' group: not LIBERO's layout (data/demo_<i>/states, actions, obs/...), as "
                "LIBERO's scripts/create_dataset.py writes it."
            )
        self.data = self._f["data"]
        demos = [k for k in self.data if _DEMO.match(k)]
        if not demos:
            self.close()
            raise ValueError(f"{path}: data/ holds no demo_<i> groups (it has {sorted(self.data)[:5]}).")
        self.demo_names = sorted(demos, key=lambda k: int(_DEMO.match(k).group(1)))
        first = self.data[self.demo_names[0]]
        missing = [k for k in ("states", "actions") if k not in first]
        cams = [k for k in HDF5_CAMERAS if k in first.get("obs", {})]
        if missing or not cams:
            self.close()
            raise ValueError(
                f"{path}: {self.demo_names[0]} lacks {missing + ([] if cams else ['obs/agentview_rgb'])}; a LIBERO "
                "demonstration needs states, actions and obs/agentview_rgb and/or obs/eye_in_hand_rgb (replay "
                "compares the recorded camera images)."
            )
        self.cameras = [HDF5_CAMERAS[k] for k in cams]
        self.image_shape = tuple(int(x) for x in first["obs"][cams[0]].shape[1:])

    def attr(self, name: str, default: Any = None) -> Any:
        value = self.data.attrs.get(name, default)
        return value.decode() if isinstance(value, bytes) else value

    def json_attr(self, name: str) -> dict:
        value = self.attr(name)
        return json.loads(value) if value else {}

    @property
    def bddl_file_name(self) -> str | None:
        return self.attr("bddl_file_name") or self.json_attr("env_args").get("bddl_file")

    @property
    def image_convention(self) -> str:
        """The orientation the file's images were taken in: robosuite 1.4's default is ``opengl``."""
        return self.attr("macros_image_convention", "opengl")

    @property
    def control_freq(self) -> int:
        return int(self.json_attr("env_args").get("env_kwargs", {}).get("control_freq", 20))

    def read(self, name: str, image_convention: str) -> Demo:
        """One demonstration, its images turned into ``image_convention`` (this process's robosuite macro)."""
        g = self.data[name]
        states, actions = np.asarray(g["states"][()], dtype=np.float64), np.asarray(g["actions"][()], np.float64)
        frames = {}
        for key, cam in HDF5_CAMERAS.items():
            if cam in self.cameras:
                images = np.asarray(g["obs"][key][()], dtype=np.uint8)
                frames[cam] = images[:, ::-1] if image_convention != self.image_convention else images
        lengths = {"states": len(states), "actions": len(actions), **{c: len(f) for c, f in frames.items()}}
        if len(set(lengths.values())) != 1 or actions.ndim != 2 or actions.shape[1] != 7 or len(actions) < 1:
            raise ValueError(
                f"{self.path}: {name} is malformed: lengths {lengths}, actions {actions.shape}; each of states, "
                "actions and the obs images needs one row per step, actions 7 columns."
            )
        model_file = g.attrs.get("model_file")
        if isinstance(model_file, bytes):
            model_file = model_file.decode()
        return Demo(name, int(_DEMO.match(name).group(1)), states, actions, frames, model_file or None)

    def close(self) -> None:
        self._f.close()


def resolve_task(bddl_file_name: str | None, suite: str | None, task_id: int | None) -> tuple[str, int]:
    """(suite, task id) for a file: from ``--suite`` / ``--task_id``, checked against the file's bddl name, or
    found from that name alone (the suite whose task has the same bddl file)."""
    from lerobot.envs.libero import _get_suite

    wanted = Path(bddl_file_name).name if bddl_file_name else None
    if suite is not None and task_id is not None:
        task = _get_suite(suite).tasks[task_id] if 0 <= task_id < len(_get_suite(suite).tasks) else None
        if task is None:
            raise ValueError(f"--task_id={task_id} is out of range for {suite}.")
        if wanted is not None and task.bddl_file != wanted:
            raise ValueError(
                f"task mismatch: the file was recorded on {wanted}, but --suite={suite} --task_id={task_id} is "
                f"{task.bddl_file}. Drop --task_id (and --suite) to select the task from the file, or fix them."
            )
        return suite, task_id
    if wanted is None:
        raise ValueError("the file names no bddl file (data.attrs['bddl_file_name']); pass --suite and --task_id.")
    folder = Path(bddl_file_name).parent.name
    matches = []
    for name in [suite] if suite else SUITES:
        for i, task in enumerate(_get_suite(name).tasks):
            if task.bddl_file == wanted:
                matches.append((task.problem_folder != folder, name, i))
    if not matches:
        where = f"suite {suite}" if suite else f"the suites {list(SUITES)}"
        raise ValueError(
            f"task mismatch: no task of {where} uses {wanted}, the file's bddl file; pass the suite it belongs to "
            "with --suite, or drop --suite."
        )
    _, name, i = min(matches)  # prefer the suite whose folder the file names (libero_10 and libero_90 share files)
    return name, i


ASSET_TAGS = ("mesh", "texture", "hfield", "skin")
FILE_ATTRS = ("file", "fileback", "filedown", "filefront", "fileleft", "fileright", "fileup")


def _asset_roots() -> dict[str, Path]:
    """Folder name in a recorded asset path -> where that folder's contents are installed here."""
    import robosuite
    from libero.libero import get_libero_path

    return {"robosuite": Path(robosuite.__file__).parent, "assets": Path(get_libero_path("assets"))}


def local_model_xml(xml: str, demo: str = "the demo", roots: dict[str, Path] | None = None) -> str:
    """A recorded MJCF with every mesh and texture file found in this installation.

    A file that exists is kept. Otherwise its path is cut after a ``robosuite`` folder (robosuite's own
    meshes: ``.../robosuite/models/assets/robots/panda/...``) or an ``assets`` folder (LIBERO's:
    ``.../libero/libero/assets/stable_scanned_objects/...``) and joined to that folder here, the last such
    folder of the path first; the first candidate that exists wins. A file found nowhere raises, naming it.
    """
    roots = _asset_roots() if roots is None else roots
    root = ET.fromstring(xml)
    missing = []
    for elem in root.iter():
        if elem.tag not in ASSET_TAGS:
            continue
        for attr in FILE_ATTRS:
            old = elem.get(attr)
            if not old or Path(old).is_file():
                continue
            parts = Path(old).parts
            candidates = [roots[p].joinpath(*parts[i + 1 :]) for i, p in enumerate(parts) if p in roots][::-1]
            found = next((c for c in candidates if c.is_file()), None)
            if found is None:
                missing.append(old)
            else:
                elem.set(attr, str(found))
    if missing:
        raise FileNotFoundError(
            f"{demo}'s model_file names {len(missing)} asset file(s) found neither at their recorded path nor under "
            f"this installation's robosuite or LIBERO assets ({', '.join(str(r) for r in roots.values())}), e.g. "
            f"{missing[0]}; install the LIBERO assets the file was recorded with."
        )
    return ET.tostring(root, encoding="unicode")
