"""Reading the ``--help`` of the package's CLIs (``lerobot_tag.cli_help``) back into its options."""

import dataclasses
import re
import typing

OPTION = re.compile(r"^  (-h, )?(--[\w.]+)")
DEFAULT = "(default: "


def entries(text: str) -> dict[str, list[str]]:
    """Option -> the text of each entry listing it (an entry runs until the next option or a blank line)."""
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


def description(option: str, entry: str) -> str:
    """An entry's help text without its option, its metavar (``--num_episodes int``) and its default."""
    head, _, rest = entry.partition(f"{option} ")
    assert not head.strip(" -h,"), entry
    text = rest.split(" ", 1)[1] if " " in rest else ""  # the first word is the metavar
    return text.rpartition(DEFAULT)[0].strip() if DEFAULT in text else text.strip()


def options(cls, prefix: str = "") -> dict[str, object]:
    """Every command-line option of a config dataclass (nested dataclasses as ``--<field>.*``) -> its default."""
    out = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out |= options(hints[f.name], f"{prefix}{f.name}.")
        else:
            out[f"--{prefix}{f.name}"] = f.default_factory() if f.default is dataclasses.MISSING else f.default
    return out


def undocumented(text: str) -> dict[str, str]:
    """The options of a help text listed without a description or without a default (option -> its entry)."""
    bad = {}
    for option, listed in entries(text).items():
        for entry in listed:
            if option != "--help" and (DEFAULT not in entry or not re.search(r"[a-z]", description(option, entry))):
                bad[option] = entry
    return bad
