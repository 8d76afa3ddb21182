"""``lerobot-tag-synthesize``: counterfactual ``_erased`` / ``_background`` streams for a LeRobotDataset.

Example::

    lerobot-tag-synthesize --dataset.repo_id=me/pick_place --dataset.root=data/pick_place \
        --output.root=data/pick_place_tag --cameras=front

Shards (``--num_shards=N --shard_index=i``, each with its own ``--output.root``) are merged with
``lerobot-edit-dataset --operation.type merge``. See docs/synthesis.md.
"""

import json
import logging

from lerobot.configs import parser

from .config import SynthesizeConfig
from .runner import run


@parser.wrap()
def synthesize(cfg: SynthesizeConfig) -> dict:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    report = run(cfg)
    print(
        json.dumps(
            {"output": cfg.output.root, **report["summary"], "stage_fps": report["stage_fps"]}, indent=2
        )
    )
    return report


def main() -> None:
    synthesize()


if __name__ == "__main__":
    main()
