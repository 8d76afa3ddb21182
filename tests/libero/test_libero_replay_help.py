"""``lerobot-tag-libero-replay --help``: every flag listed once, each with a description and its default.

Needs no LIBERO (the help imports none), so it runs in both venvs."""

import dataclasses
import re
import subprocess
import sys
import typing
from pathlib import Path

from lerobot_tag.envs.libero.replay_cli import LiberoReplayConfig
from lerobot_tag.synthesis.cli_help import default_text

OPTION = re.compile(r"^  (-h, )?(--[\w.]+)")
DEFAULT = re.compile(r"\(default: [^)]*\)")


def entries(text: str) -> dict[str, list[str]]:
    """Flag -> the text of each entry listing it (an entry runs until the next flag or a blank line)."""
    out: dict[str, list[str]] = {}
    current = None
    for line in text.splitlines():
        m = OPTION.match(line)
        if m:
            current = m.group(2)
            out.setdefault(current, []).append(line)
        elif current and line.startswith("    "):
            out[current][-1] += " " + line
        else:
            current = None
    return {k: [" ".join(e.split()) for e in v] for k, v in out.items()}


def fields(cls, prefix="") -> dict[str, typing.Any]:
    """Every flag of a config dataclass -> its default."""
    out = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out |= fields(hints[f.name], f"{prefix}{f.name}.")
        else:
            out[f"--{prefix}{f.name}"] = f.default_factory() if f.default is dataclasses.MISSING else f.default
    return out


def test_every_flag_has_a_description_and_a_default():
    cli = Path(sys.executable).with_name("lerobot-tag-libero-replay")
    proc = subprocess.run([str(cli), "--help"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    listed = entries(proc.stdout)
    expected = fields(LiberoReplayConfig)
    assert set(expected) <= set(listed), f"missing: {set(expected) - set(listed)}"
    assert not {k: v for k, v in listed.items() if len(v) > 1}, "a flag listed twice"
    assert "Config file for" not in proc.stdout  # no pseudo-flag for the env group
    for flag, entry in ((k, v[0]) for k, v in listed.items()):
        head = re.sub(r"^(-h, )?--[\w.]+ ?(\[?[\w\[\]]+\]?)?", "", entry)  # the flag and its type
        description = DEFAULT.sub("", head).strip()
        assert len(description) > 10, f"{flag} has no description: {entry!r}"
        if flag != "-h" and flag != "--help":
            assert DEFAULT.search(entry), f"{flag} has no default: {entry!r}"
    for flag, default in expected.items():
        assert f"(default: {default_text(default)})" in listed[flag][0], listed[flag][0]
    threshold = listed["--max_state_error"][0]
    assert "(default: 0.001)" in threshold and "0.02" in threshold  # the default and what it was measured against
