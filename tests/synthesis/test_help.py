"""``lerobot-tag-synthesize --help``: every option listed once, every numeric option with its default."""

import dataclasses
import sys
import typing

import pytest
from help_output import entries, undocumented

from lerobot_tag.cli_help import default_text
from lerobot_tag.synthesis import cli
from lerobot_tag.synthesis.config import ExecutorConfig, SlurmExecutorConfig, SynthesizeConfig


def help_text(args, monkeypatch, capsys) -> str:
    monkeypatch.setattr(sys, "argv", ["lerobot-tag-synthesize", *args])
    cli.main()
    return capsys.readouterr().out


def fields(cls, prefix="") -> dict[str, dataclasses.Field]:
    """Every command-line option of a config dataclass -> its field (the executor choice left out)."""
    out = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out |= fields(tp, f"{prefix}{f.name}.")
        elif ExecutorConfig not in typing.get_args(tp):
            out[f"--{prefix}{f.name}"] = (f, tp)
    return out


def default_of(f: dataclasses.Field):
    return f.default_factory() if f.default is dataclasses.MISSING else f.default


def check(text: str, expected: dict) -> None:
    listed = entries(text)
    repeated = {k: len(v) for k, v in listed.items() if len(v) > 1}
    assert not repeated, f"listed more than once: {repeated}"
    assert "Config file for" not in text
    assert set(expected) <= set(listed), f"missing: {set(expected) - set(listed)}"
    for option, (f, tp) in expected.items():
        entry = listed[option][0]
        if tp in (int, float, bool):
            assert f"(default: {default_text(default_of(f))})" in entry, entry
        assert "(default: " in entry, entry
        assert "{'option_strings'" not in entry  # a bare % in a comment would print argparse internals
    assert undocumented(text) == {}  # every option has a description as well as its default


def test_help_lists_each_option_once_with_defaults(monkeypatch, capsys):
    text = help_text(["--help"], monkeypatch, capsys)
    expected = fields(SynthesizeConfig)
    check(text, expected)
    numeric = [o for o, (_, tp) in expected.items() if tp in (int, float)]
    assert {"--max_attempts", "--dilation_kernel", "--detection.initial_threshold", "--inpaint.radius"} <= set(numeric)
    assert entries(text)["--detection.background_max_area_fraction"][0].endswith("(default: 0.15)")
    assert "--executor.type" in entries(text) and "--executor.partition" not in text  # scoped, as in LeRobot
    assert text.splitlines()[0].startswith("usage: lerobot-tag-synthesize --dataset.repo_id=ID")


@pytest.mark.parametrize("args", [["--executor.type=slurm", "--help"], ["--executor=slurm", "-h"]])
def test_help_of_a_chosen_executor_lists_its_options(args, monkeypatch, capsys):
    text = help_text(args, monkeypatch, capsys)
    expected = fields(SynthesizeConfig) | fields(SlurmExecutorConfig, "executor.")
    check(text, expected)
    assert "(default: 8)" in entries(text)["--executor.cpus_per_task"][0]
