"""Installing the distribution makes the TAG policy types known to LeRobot's scripts with no extra flag."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from lerobot_tag import registry

REPO = Path(__file__).resolve().parents[1]


def builtin_types() -> str:
    """Every built-in TAG type and its policy class's name, from the registry, as the subprocess's argument (JSON):
    the subprocess itself must not import lerobot_tag before LeRobot's plugin discovery does."""
    return json.dumps({name: registry.get(name).policy_cls.__name__ for name in registry.BUILTIN})


DISCOVER = textwrap.dedent(
    """
    import json
    import sys
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.utils.import_utils import register_third_party_plugins
    TYPES = json.loads(sys.argv[1])
    assert TYPES and not set(TYPES) & set(PreTrainedConfig.get_known_choices())
    assert "lerobot_tag" not in sys.modules
    register_third_party_plugins()  # what lerobot-train and lerobot-eval do first
    assert set(TYPES) <= set(PreTrainedConfig.get_known_choices())
    from lerobot.policies.factory import get_policy_class
    assert {t: get_policy_class(t).__name__ for t in TYPES} == TYPES
    import lerobot_tag
    print(lerobot_tag.__file__)
    """
)


def run(code: str, cwd: Path, *args: str, pythonpath: str | None = None) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    env.pop("PYTHONPATH", None)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    result = subprocess.run(
        [sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout.strip().splitlines()[-1]


def test_discovery_from_the_editable_install(tmp_path):
    module_file = run(DISCOVER, tmp_path, builtin_types())
    assert Path(module_file).is_relative_to(REPO)


def test_discovery_from_a_built_wheel(tmp_path):
    """A real (non-editable) install: build the wheel, install it alone, import it from there."""
    wheels, site = tmp_path / "wheels", tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels), str(REPO)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = wheels.glob("lerobot_policy_tag-*.whl")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    assert (site / "lerobot_policy_tag" / "__init__.py").is_file()
    module_file = run(DISCOVER, tmp_path, builtin_types(), pythonpath=str(site))
    assert Path(module_file).is_relative_to(site)


def test_discover_packages_path_flag_loads_the_plugin(tmp_path):
    code = textwrap.dedent(
        """
        import sys
        from dataclasses import dataclass
        from lerobot.configs import parser
        from lerobot.configs.policies import PreTrainedConfig

        @dataclass
        class Cfg:
            policy: PreTrainedConfig | None = None

        @parser.wrap()
        def main(cfg: Cfg):
            print(type(cfg.policy).__name__, cfg.policy.guidance_scale, cfg.policy.uncond_mode)

        assert "lerobot_tag" not in sys.modules
        main()
        """
    )
    out = run(
        code,
        tmp_path,
        "--policy.discover_packages_path=lerobot_tag",
        "--policy.type=tag_pi0",
        "--policy.guidance_scale=1.5",
        "--policy.uncond_mode=black",
        "--policy.device=cpu",
    )
    assert out == "TAGPI0Config 1.5 black"
