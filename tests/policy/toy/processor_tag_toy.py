"""``tag_toy``'s pipelines: the default steps, TAG's swap and the built-in word tokenizer."""

from __future__ import annotations

from lerobot.processor import make_default_policy_processor_steps, make_policy_processor_pipelines

from lerobot_tag.policies.common.processor import swap_step, tokenizer_step


def make_tag_toy_pre_post_processors(config, dataset_stats=None):
    steps = make_default_policy_processor_steps(config, dataset_stats)
    input_steps = [
        steps.rename_observations,
        steps.add_batch_dim,
        swap_step(config),
        tokenizer_step(config, padding="max_length"),
        steps.to_device,
        steps.normalize,
    ]
    return make_policy_processor_pipelines(input_steps=input_steps, output_steps=[steps.unnormalize, steps.to_cpu])
