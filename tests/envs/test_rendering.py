"""Scenes of one layout share a render context (envs/rendering.py) and render every pixel as a
``mujoco.Renderer`` of their own would, perturbations, hidden geoms and segmentation included."""

import mujoco
import numpy as np

from lerobot_tag.envs import rendering

from .conftest import seeded_actions


def _reference(env, camera: str, hidden=None, segmentation: bool = False) -> np.ndarray:
    """The same view through a fresh ``mujoco.Renderer`` of this env's model, shadows and reflections off."""
    saved = None
    if hidden is not None:
        saved = env.model.geom_rgba[hidden, 3].copy()
        env.model.geom_rgba[hidden, 3] = 0.0
    with mujoco.Renderer(env.model, env.image_size, env.image_size) as r:
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        r.update_scene(env.data, camera=camera)
        if segmentation:
            r.enable_segmentation_rendering()
        out = r.render().copy()
    if saved is not None:
        env.model.geom_rgba[hidden, 3] = saved
    return out


def test_scenes_sharing_a_context_render_what_their_own_renderer_would(make_tag_env):
    envs = [
        make_tag_env(task="reach", num_distractors=6, perturbation=p, image_size=64)
        for p in ("texture,lighting,camera", "none", "texture,lighting,camera")
    ]
    for i, env in enumerate(envs):
        env.reset(seed=10 + i)
    assert envs[0].renderer._context is envs[1].renderer._context is envs[2].renderer._context
    for step, action in enumerate(seeded_actions(0, 3)):  # the scenes take turns on the shared context
        for env in envs:
            env.step(action)
            for camera in ("front", "wrist"):
                np.testing.assert_array_equal(env._render(camera), _reference(env, camera))
            if step == 0:
                hidden = env.movable_geoms()
                np.testing.assert_array_equal(env._render("front", hidden), _reference(env, "front", hidden))
                np.testing.assert_array_equal(
                    env._render("front", segmentation=True), _reference(env, "front", segmentation=True)
                )


def test_another_layout_gets_its_own_context(make_tag_env):
    reach = make_tag_env(task="reach", num_distractors=3, image_size=64)
    place = make_tag_env(task="pick_place", num_distractors=3, image_size=64)
    reach.reset(seed=0)
    place.reset(seed=0)
    assert reach.renderer._context is not place.renderer._context
    np.testing.assert_array_equal(place._render("front"), _reference(place, "front"))


def test_freed_contexts_are_built_again_for_new_and_earlier_scenes(make_tag_env):
    first = make_tag_env(task="reach", num_distractors=3, image_size=64)
    first.reset(seed=0)
    old = first.renderer._context
    rendering.free_shared_contexts()
    second = make_tag_env(task="reach", num_distractors=3, image_size=64)
    second.reset(seed=0)
    assert second.renderer._context is not old
    np.testing.assert_array_equal(second._render("front"), _reference(second, "front"))
    np.testing.assert_array_equal(first._render("front"), _reference(first, "front"))  # a renderer made before
    assert first.renderer._context is second.renderer._context
