"""``--help`` for a draccus config, each option listed once and with its description and default.

Every CLI of this package whose config is a draccus dataclass prints its help through :func:`format_help`
(``lerobot-tag-record``, ``-synthesize``, ``-attention``, ``-experiment``); an option's description is its
field's comment in the config's source (inline, else the comment above it), as draccus reads it.

LeRobot's scoped help (``lerobot.configs.parser.print_scoped_help``, what ``lerobot-train --help`` prints)
walks draccus's wrappers and inherits three of its quirks, which ``lerobot-train --help`` shows too:

- every nested dataclass adds a pseudo-option ``--<group>`` ("Config file for <group>") to the list of
  options besides its own group of ``--<group>.*`` options, so ``--env`` or ``--dataset`` appear twice;
- an option without a comment gets draccus's placeholder help ``" "``, which Python 3.12's argparse
  treats as no help at all, so the formatter never appends its default (``--num_episodes int`` alone);
- help text goes through ``%``-formatting, so a comment saying ``15% rule`` prints argparse internals.

This walks the same wrappers but lists only real options, writes every default into the help text itself
and escapes ``%``. A choice field (``lerobot-tag-synthesize --executor.type``) lists its options once a type
is given, as in LeRobot (``--executor.type=slurm --help``). Parsing is untouched: this only prints.
"""

from __future__ import annotations

import argparse
import inspect
import json
from collections.abc import Sequence

from draccus.choice_types import CHOICE_TYPE_KEY
from draccus.help_formatter import SimpleHelpFormatter
from draccus.utils import CONFIG_ARG
from draccus.wrappers import DataclassWrapper
from draccus.wrappers.choice_wrapper import ChoiceWrapper, UnionWrapper
from draccus.wrappers.field_wrapper import FieldWrapper


class _Formatter(SimpleHelpFormatter):
    def _get_help_string(self, action: argparse.Action) -> str:
        return action.help  # the default is already written into it (see _field_help)


def _escape(text: str) -> str:
    return text.replace("%", "%%")


def _description(wrapper) -> str:
    return _escape(inspect.cleandoc(wrapper.description or ""))


def default_text(value) -> str:
    """A default as one would type it on the command line."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "None"
    if isinstance(value, str):
        return value if value else '""'
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    return str(value)


def _field_help(field: FieldWrapper) -> str:
    text = " ".join((field.help or "").split())
    default = f"(default: {default_text(field.default)})"
    return _escape(f"{text} {default}" if text else default)


def selected_choice(dest: str, args: Sequence[str]) -> str | None:
    """The ``--<dest>.type`` given on the command line, if any."""
    flag = f"--{dest}.{CHOICE_TYPE_KEY}"
    for i, arg in enumerate(args):
        if arg.startswith(f"{flag}="):
            return arg.split("=", 1)[1]
        if arg == flag and i + 1 < len(args):
            return args[i + 1]
    return None


def _register(wrapper, parser: argparse.ArgumentParser, args: Sequence[str], describe: bool = True) -> None:
    if isinstance(wrapper, UnionWrapper):  # ``X | None``: only its dataclass / choice members have options
        for child in wrapper._children:
            if isinstance(child, DataclassWrapper | ChoiceWrapper):
                _register(child, parser, args)
    elif isinstance(wrapper, ChoiceWrapper):
        choices = wrapper._children
        selected = selected_choice(wrapper.dest, args)
        group = parser.add_argument_group(title=wrapper.title, description=_description(wrapper))
        flag = f"--{wrapper.dest}.{CHOICE_TYPE_KEY}"
        hint = "" if selected in choices else f" Add {flag}=<type> to --help for its options."
        group.add_argument(
            flag, choices=list(choices), help=_escape(f"One of {', '.join(choices)}.{hint} (default: None)")
        )
        if selected in choices:
            _register(choices[selected], parser, args, describe=False)  # the choice's group describes it
    elif isinstance(wrapper, DataclassWrapper):
        fields = [c for c in wrapper._children if isinstance(c, FieldWrapper)]
        if fields:
            group = parser.add_argument_group(
                title=wrapper.title, description=_description(wrapper) if describe else None
            )
            for f in fields:
                options = {k: v for k, v in f.arg_options.items() if k != "required"}
                options["help"] = _field_help(f)
                group.add_argument(*f.option_strings, **options)
        for child in wrapper._children:
            if not isinstance(child, FieldWrapper):
                _register(child, parser, args)


def format_help(
    config_class: type,
    prog: str,
    args: Sequence[str] = (),
    usage: str | None = None,
    description: str | None = None,
    epilog: str | None = None,
) -> str:
    parser = argparse.ArgumentParser(
        prog=prog, usage=usage, description=description, epilog=epilog, formatter_class=_Formatter, add_help=False
    )
    parser.add_argument("-h", "--help", action="store_true", help="show this help message and exit")
    parser.add_argument(
        f"--{CONFIG_ARG}",
        type=str,
        help="a JSON or YAML file with any of the settings below; flags given here override it (default: None)",
    )
    _register(DataclassWrapper(config_class), parser, list(args))
    return parser.format_help()


def print_help_if_asked(
    config_class: type,
    prog: str,
    args: Sequence[str],
    usage: str | None = None,
    description: str | None = None,
    epilog: str | None = None,
) -> bool:
    """Print :func:`format_help` and return True when ``args`` (``sys.argv[1:]``) ask for help (``-h``,
    ``--help``); a CLI calls this before LeRobot's ``parser.wrap`` would print its own help."""
    if "-h" not in args and "--help" not in args:
        return False
    print(format_help(config_class, prog, args, usage=usage, description=description, epilog=epilog))
    return True


def doc_summary(doc: str) -> str:
    """A module docstring's first paragraph on one line, its double backquotes dropped."""
    return " ".join(doc.split("\n\n")[0].replace("``", "").split())
