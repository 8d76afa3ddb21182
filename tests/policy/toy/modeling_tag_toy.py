"""``tag_toy``'s adapter: the model and policy hooks of lerobot_tag.guidance.adapter, nothing else."""

from __future__ import annotations

from torch import Tensor

from lerobot_tag.guidance import GuidedSamplerMixin, TAGPolicyMixin

from .configuration_tag_toy import TAGToyConfig
from .toy_flow import ToyFlowModel, ToyFlowPolicy


class TAGToyModel(GuidedSamplerMixin, ToyFlowModel):
    def embed_images(self, images: list[Tensor]) -> list[Tensor]:
        return [self.embed_image(image) for image in images]

    def tag_prefix_cache(self, img_embs, img_masks, inputs: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        return self.run_prefix(img_embs, img_masks, inputs["tokens"], inputs["masks"], inputs["state"])

    def tag_denoise(self, prefix: tuple[Tensor, Tensor], x_t: Tensor, timestep: Tensor) -> Tensor:
        return self.denoise_step(*prefix, x_t, timestep)

    def tag_cond_prefix(self, prefix: tuple[Tensor, Tensor], bsize: int) -> tuple[Tensor, Tensor]:
        return tuple(p[:bsize] for p in prefix)


class TAGToyPolicy(TAGPolicyMixin, ToyFlowPolicy):
    config_class = TAGToyConfig
    name = "tag_toy"
    tag_model_class = TAGToyModel

    def _tag_preprocess_images(self, batch: dict[str, Tensor]) -> tuple[list[Tensor], list[Tensor]]:
        return self.prepare_images(batch)
