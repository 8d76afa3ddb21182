"""``lerobot-tag-synthesize``: counterfactual ``_erased`` / ``_background`` streams for a LeRobotDataset.

Example::

    lerobot-tag-synthesize --dataset.repo_id=me/pick_place --dataset.root=data/pick_place \
        --output.root=data/pick_place_tag --cameras=front

Large datasets run in shards as a datatrove pipeline, merged into ``--output.root`` when all are done:
``--num_shards=N --executor.type=local --executor.workers=K`` on one machine, or ``--executor.type=slurm
--executor.partition=...`` on a cluster (``--executor=local`` is short for ``--executor.type=local``).
Without an executor, ``--num_shards=N --shard_index=i`` runs one shard by hand, each with its own
``--output.root``, merged with ``lerobot-edit-dataset --operation.type merge``. See docs/synthesis.md.
"""

import json
import logging
import os
import sys

from lerobot.configs import parser

from ..cli_help import format_help
from .config import SynthesizeConfig
from .runner import run

USAGE = "%(prog)s --dataset.repo_id=ID [--dataset.root=DIR] --output.root=DIR [--cameras=front] [--option=value ...]"


@parser.wrap()
def synthesize(cfg: SynthesizeConfig) -> dict | None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    if cfg.executor is None:
        report = run(cfg)
    else:
        from .distributed import run_distributed  # datatrove is imported only for executor runs

        report = run_distributed(cfg)
        if report is None:  # Slurm: submitted (or written, with --executor.dry_run), finished later
            return None
    print(json.dumps({"output": cfg.output.root, **report["summary"], "stage_fps": report["stage_fps"]}, indent=2))
    return report


def executor_shorthand(args: list[str]) -> list[str]:
    """``--executor=local`` for ``--executor.type=local`` (draccus names a choice only through ``.type``)."""
    return [f"--executor.type={a.split('=', 1)[1]}" if a.startswith("--executor=") else a for a in args]


def print_help(args: list[str]) -> None:
    """Each option once, with its default (see ``cli_help``; LeRobot's own help lists neither)."""
    description = __doc__.split("\n\n")[0].strip("`").replace("``", "")
    print(
        format_help(
            SynthesizeConfig,
            "lerobot-tag-synthesize",
            args,
            usage=USAGE,
            description=description,
            epilog="Full guide: docs/synthesis.md.",
        )
    )


def main() -> None:
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints a banner per video at its default level
    sys.argv[1:] = executor_shorthand(sys.argv[1:])
    if "-h" in sys.argv[1:] or "--help" in sys.argv[1:]:
        print_help(sys.argv[1:])
        return
    synthesize()


if __name__ == "__main__":
    main()
