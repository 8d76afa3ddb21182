"""What every TAG policy does on top of its LeRobot base policy, written once.

``TAGPolicyMixin`` goes *before* the LeRobot policy class
(``class TAGPI0Policy(TAGPolicyMixin, PI0Policy)``). It builds the policy around the TAG model
module, refuses training batches that skipped the counterfactual swap, makes and caches the uncond
image embeddings (wrist and other unguided cameras shared by both branches, static images embedded
once per episode), runs the guided sampler, skips the uncond branch at w == 1, loads checkpoints
strictly and adds the TAG section to the model card.

A policy supplies the policy hooks of :class:`~.adapter.TAGPolicyAdapter` (at least ``tag_model_class``);
its model module the hooks of :class:`~.adapter.TAGModelAdapter`. The mixin calls nothing else of the
base policy but the members listed in :data:`~.adapter.POLICY_BASE_MEMBERS`.
"""

from __future__ import annotations

import builtins
from pathlib import Path

import torch
from torch import Tensor

from lerobot.configs import PreTrainedConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import OBS_STATE

from ..counterfactual import COUNTERFACTUAL_SWAP_STEP, SWAPPED_KEY, training_context
from .adapter import TAGPolicyAdapter, check_model_adapter
from .construction import building, check_built
from .inputs import check_camera_layout, check_finite, image_keys, warn_if_resized
from .loading import check_checkpoint_dir, load_strict, read_weights, resolve_weights_file
from .uncond import UncondImageSource


class TAGPolicyMixin(TAGPolicyAdapter):
    """Target-Agnostic Guidance for a LeRobot flow-matching policy (see the module docstring)."""

    # --- construction ------------------------------------------------------------------------------
    @classmethod
    def tag_base_policy(cls) -> type[PreTrainedPolicy]:
        """The LeRobot policy this TAG type extends (the first non-TAG policy class of its MRO)."""
        return next(c for c in cls.__mro__ if issubclass(c, PreTrainedPolicy) and not issubclass(c, TAGPolicyMixin))

    def __init__(self, config, **kwargs):
        base = self.tag_base_policy()
        model_class = getattr(type(self), "tag_model_class", None)
        if model_class is None:
            raise TypeError(f"{type(self).__name__} names no tag_model_class (the TAG model module to build).")
        # LeRobot's own constructor, building the TAG model module where it builds its own (see .construction).
        with building(model_class, base):
            super().__init__(config, **kwargs)
        check_built(self, model_class, base)
        check_model_adapter(self.model)
        dataset_meta = getattr(config, "_runtime_dataset_meta", None)  # set by LeRobot's make_policy
        if dataset_meta is not None:
            # This run's swap settings and dataset, for a swap step loaded from an earlier run's checkpoint.
            training_context.register(
                training_context.TrainingContext(
                    Path(dataset_meta.root),
                    config.counterfactual_prob,
                    tuple(config.guided_camera_keys) if config.image_features else (),
                    repo_id=getattr(dataset_meta, "repo_id", None),
                    image_transforms=training_context.dataset_image_transforms(dataset_meta),
                )
            )
        self._uncond_source = UncondImageSource(config)
        # (mode, camera) -> (the uncond image, its embedding), for the static modes.
        self._static_uncond_cache: dict[tuple[str, str], tuple[Tensor, Tensor]] = {}
        self._resize_warned: set[str] = set()  # cameras already warned about (another size than trained on)

    # --- training ------------------------------------------------------------------------------------
    def forward(self, batch: dict[str, Tensor], *args, **kwargs):
        """The base policy's training loss; refuses batches that skipped the counterfactual swap."""
        self._tag_check_inputs(batch)
        if self.training and self.config.counterfactual_prob > 0 and SWAPPED_KEY not in batch:
            base = self.config.tag_base_type
            raise ValueError(
                f"counterfactual_prob={self.config.counterfactual_prob}, but this training batch went through no "
                f"{COUNTERFACTUAL_SWAP_STEP} step: either no {self.name} preprocessor ran on it, or the preprocessor "
                f"came from a checkpoint without the step (a {base} checkpoint such as lerobot/{base}_base). Convert "
                f"the checkpoint first, then train from the converted one: python -m "
                f"lerobot_tag.policies.{self.name}.convert --pretrained_path=<checkpoint> --output_dir=<dir>, then "
                "lerobot-train --policy.path=<dir> ... (or --policy.counterfactual_prob=0)."
            )
        return super().forward(batch, *args, **kwargs)

    def reset(self):
        """Clear the action queue and the per-episode uncond embeddings."""
        super().reset()
        if hasattr(self, "_static_uncond_cache"):
            self._static_uncond_cache.clear()

    # --- guided inference --------------------------------------------------------------------------
    @property
    def guidance_residual_norms(self) -> Tensor | None:
        """``||v_c - v_u||`` per Euler step and sample, (num_steps, B), of the last guided chunk (NaN at
        steps outside the guidance interval, where the uncond branch is not computed)."""
        return self.model.last_guidance_residual_norms

    def _tag_check_inputs(self, batch: dict[str, Tensor]) -> None:
        """Cameras (channels first), counterfactual streams and the state must be finite (see :mod:`.inputs`);
        a camera of another size than the policy was trained on is warned about once."""
        cameras = self.config.image_features
        check_camera_layout(batch, cameras)
        check_finite(batch, [*image_keys(batch, cameras), OBS_STATE])
        warn_if_resized(batch, cameras, self._resize_warned)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self._tag_action_chunk(batch, super().predict_action_chunk, **kwargs)

    def _tag_action_chunk(self, batch: dict[str, Tensor], plain, **kwargs) -> Tensor:
        """A chunk of a preprocessed batch: ``plain(batch, **kwargs)`` (the base's own sampler) where guidance
        changes nothing, else the guided sampler. A base whose ``select_action`` samples through another
        method than ``predict_action_chunk`` (SmolVLA's ``_get_action_chunk``) routes that method here."""
        # Settings changed on a live policy (a sweep, the attention tool, an RTC loop) get the constructor's checks.
        self.config.validate_tag_fields()
        self._tag_check_inputs(batch)
        if not self.config.guides:
            # w == 1: v_u + 1 (v_c - v_u) = v_c, or no step in the guidance interval: the plain policy,
            # the uncond branch is not computed.
            self.model.last_guidance_residual_norms = None
            return plain(batch, **kwargs)
        return self._guided_action_chunk(batch, **kwargs)

    def _guided_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        self.eval()
        camera_keys = [k for k in self.config.image_features if k in batch]
        guided = [k for k in camera_keys if k in set(self.config.guided_camera_keys)]
        if not guided:
            raise ValueError(
                f"guidance_scale={self.config.guidance_scale} but none of the guided cameras "
                f"{self.config.guided_camera_keys} is in the batch; set --policy.guidance_scale=1 to run the "
                "plain policy."
            )
        images, img_masks = self._tag_preprocess_images(batch)
        cond_embs = self.model.embed_images(images)
        uncond_embs = list(cond_embs)  # wrist (and any unguided or empty camera) is shared by both branches
        for key, emb in self._uncond_embeddings(batch, guided).items():
            uncond_embs[camera_keys.index(key)] = emb
        actions = self.model.sample_actions_guided(
            cond_embs, uncond_embs, img_masks, self._tag_prefix_inputs(batch), self.config.guidance_scale, **kwargs
        )
        return self._tag_finish_actions(actions)

    def _uncond_embeddings(self, batch: dict[str, Tensor], guided: list[str]) -> dict[str, Tensor]:
        """Embeddings of the uncond images; static ones come from the per-episode cache.

        ``guided`` is in ``image_features`` order, as the base policy's preprocessing returns images.
        """
        mode = self.config.uncond
        raw = {key: self._uncond_source(batch, key) for key in guided}
        embs: dict[str, Tensor] = {}
        if mode.is_static:
            for key, image in raw.items():
                cached = self._static_uncond_cache.get((mode.value, key))
                if cached is not None and cached[0].shape == image.shape and torch.equal(cached[0], image):
                    embs[key] = cached[1]
        todo = {key: image for key, image in raw.items() if key not in embs}
        if todo:
            # The base policy's own preprocessing (resize with pad, [-1, 1]) on a batch of only these cameras.
            images, _ = self._tag_preprocess_images(todo)
            for (key, image), emb in zip(todo.items(), self.model.embed_images(images[: len(todo)]), strict=True):
                embs[key] = emb
                if mode.is_static:
                    self._static_uncond_cache[(mode.value, key)] = (image.clone(), emb)
        return embs

    # --- checkpoints -------------------------------------------------------------------------------
    @classmethod
    def from_pretrained(
        cls: builtins.type,
        pretrained_name_or_path: str | Path,
        *,
        config: PreTrainedConfig | None = None,
        force_download: bool = False,
        resume_download: bool | None = None,
        proxies: dict | None = None,
        token: str | bool | None = None,
        cache_dir: str | Path | None = None,
        local_files_only: bool = False,
        revision: str | None = None,
        strict: bool = True,
        **kwargs,
    ):
        """Load a checkpoint of this TAG type or of its base policy (e.g. ``lerobot/pi0_base``).

        Unlike LeRobot's pi0/pi05 loaders, a missing weights file or mismatched keys are errors,
        never random weights.
        """
        hub_kwargs = {
            "force_download": force_download,
            "resume_download": resume_download,
            "proxies": proxies,
            "token": token,
            "cache_dir": cache_dir,
            "local_files_only": local_files_only,
            "revision": revision,
        }
        config_class = cls.config_class
        check_checkpoint_dir(pretrained_name_or_path)
        if config is None:
            config = PreTrainedConfig.from_pretrained(pretrained_name_or_path, **hub_kwargs)
        if not isinstance(config, config_class):
            base = config_class.tag_base_config
            if not isinstance(config, base):
                raise ValueError(
                    f"{pretrained_name_or_path} holds a {config.type!r} policy; {cls.name} loads {cls.name} and "
                    f"{config_class.tag_base_type} checkpoints."
                )
            config = config_class.from_base_config(config)
        weights = resolve_weights_file(pretrained_name_or_path, hub_kwargs)
        state_dict = read_weights(weights)
        policy = cls(config, **kwargs)
        state_dict = policy._tag_fix_state_dict(state_dict)
        load_strict(policy, state_dict, str(pretrained_name_or_path), config.model_size, strict=strict)
        policy.to(config.device)
        policy.eval()
        return policy

    def generate_model_card(self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None):
        """LeRobot's model card, naming TAG and its settings."""
        from .model_card import add_tag_section

        tags = [*(tags or []), "tag", self.config.tag_base_type]
        card = super().generate_model_card(
            dataset_repo_id, model_type, license, tags, cfg=cfg, dataset_meta=dataset_meta
        )
        return add_tag_section(card, self.config)
