"""``--help`` of lerobot-tag-record, -attention and -experiment: every option is listed once, with a description
and its default (through each CLI's real ``main``)."""

import sys

import pytest
from help_output import description, entries, options, undocumented

from lerobot_tag.attention import cli as attention_cli
from lerobot_tag.cli_help import default_text
from lerobot_tag.envs import record
from lerobot_tag.experiment import cli as experiment_cli
from lerobot_tag.pretraining import cli as pretraining_cli


def help_text(main, prog: str, monkeypatch, capsys, flag: str = "--help") -> str:
    monkeypatch.setattr(sys, "argv", [prog, flag])
    main()
    return capsys.readouterr().out


def check(text: str, config_class: type) -> dict[str, list[str]]:
    listed = entries(text)
    expected = options(config_class)
    assert set(listed) == {"--help", "--config_path", *expected}, set(listed) ^ {"--help", "--config_path", *expected}
    assert {k: len(v) for k, v in listed.items() if len(v) > 1} == {}
    assert undocumented(text) == {}
    for option, default in expected.items():
        assert listed[option][0].endswith(f"(default: {default_text(default)})"), listed[option][0]
    assert "Config file for" not in text
    return listed


@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_record_help(flag, monkeypatch, capsys):
    text = help_text(record.main, "lerobot-tag-record", monkeypatch, capsys, flag)
    listed = check(text, record.RecordConfig)
    assert len(listed) == 33  # 14 recorder options, 17 of --env (tag_clutter's), --config_path, --help
    assert listed["--num_episodes"][0].endswith("(default: 50)")
    assert listed["--env.image_size"][0].endswith("(default: 96)")
    assert "successful expert episodes" in description("--num_episodes", listed["--num_episodes"][0])
    assert text.startswith("usage: lerobot-tag-record [--env.task=reach]")


def test_attention_help(monkeypatch, capsys):
    text = help_text(attention_cli.main, "lerobot-tag-attention", monkeypatch, capsys)
    listed = check(text, attention_cli.AttentionConfig)
    assert listed["--guidance_scale"][0].endswith("(default: 1.25)")
    assert text.startswith("usage: lerobot-tag-attention --policy_path=CHECKPOINT")


def test_experiment_help(monkeypatch, capsys):
    text = help_text(experiment_cli.main, "lerobot-tag-experiment", monkeypatch, capsys)
    listed = check(text, experiment_cli.ExperimentConfig)
    assert listed["--train.steps"][0].endswith("(default: 7000)")
    assert listed["--eval.suite_settings"][0].endswith("(default: [])")
    assert text.startswith("usage: lerobot-tag-experiment [--config_path=")


def test_pretraining_help(monkeypatch, capsys):
    text = help_text(pretraining_cli.main, "python -m lerobot_tag.pretraining", monkeypatch, capsys)
    listed = check(text, pretraining_cli.PretrainConfig)
    assert listed["--seed"][0].endswith("(default: 50000000)")
    assert "disjoint from evaluation" in description("--seed", listed["--seed"][0])
    assert text.startswith("usage: python -m lerobot_tag.pretraining --policy_type=tag_pi0")


def test_undocumented_finds_an_option_without_a_description_or_default():
    text = (
        "options:\n  --a int               (default: 1)\n  --b int               b's text\n"
        "  --c int               c's text (default: 3)\n"
    )
    assert set(undocumented(text)) == {"--a", "--b"}
