"""What LeRobot's generic policy tests (tests/policies/test_policies.py) ask of every policy type,
asked of the TAG types: the factory's classes and names, construction from the type's default config
with a dataset's features, and a save / load round trip with the config passed in.

LeRobot builds each type's *default* config; a TAG type's default is the full size (a 4B-parameter
pi0 / pi05, 16 GB in float32, or SmolVLA, whose VLM config comes from the hub), so construction runs
here at the tiny size, while the full sizes' modules are checked on the meta device in
test_checkpoint.py and test_tag_smolvla.py.
"""

import inspect

import pytest
import torch

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class, make_policy_config

from .helpers import KITS

# A LeRobot dataset's features as ``dataset_to_policy_features`` gives them: one square camera, 6-d state.
DATASET_FEATURES = {
    "observation.images.laptop": PolicyFeature(FeatureType.VISUAL, (3, 84, 84)),
    "observation.state": PolicyFeature(FeatureType.STATE, (6,)),
    "action": PolicyFeature(FeatureType.ACTION, (6,)),
}


def tiny_default_config(policy_type: str):
    cfg = make_policy_config(policy_type, model_size="tiny", device="cpu")
    cfg.output_features = {k: f for k, f in DATASET_FEATURES.items() if f.type is FeatureType.ACTION}
    cfg.input_features = {k: f for k, f in DATASET_FEATURES.items() if k not in cfg.output_features}
    return cfg


@pytest.mark.parametrize("policy_type", list(KITS))
def test_get_policy_and_config_classes(policy_type):
    policy_cls = get_policy_class(policy_type)
    cfg = make_policy_config(policy_type)
    assert policy_cls.name == policy_type and cfg.type == policy_type
    # LeRobot matches the config against the class in __init__'s annotation (a string would not do).
    assert issubclass(type(cfg), inspect.signature(policy_cls.__init__).parameters["config"].annotation)
    assert cfg.model_size == "full"  # the default is the LeRobot policy's own size


@pytest.mark.parametrize("policy_type", list(KITS))
def test_policy_builds_from_defaults_with_a_datasets_features(policy_type):
    policy = get_policy_class(policy_type)(tiny_default_config(policy_type))
    assert list(policy.config.image_features) == ["observation.images.laptop"]
    assert policy.config.guided_camera_keys == ["observation.images.laptop"]


@pytest.mark.parametrize("policy_type", list(KITS))
def test_save_and_load_pretrained(tmp_path, policy_type):
    policy_cls = get_policy_class(policy_type)
    cfg = tiny_default_config(policy_type)
    policy = policy_cls(cfg)
    policy.save_pretrained(tmp_path)
    loaded = policy_cls.from_pretrained(tmp_path, config=cfg)
    torch.testing.assert_close(list(policy.parameters()), list(loaded.parameters()), rtol=0, atol=0)
