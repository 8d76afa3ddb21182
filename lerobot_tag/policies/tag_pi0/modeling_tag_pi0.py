"""``tag_pi0``: LeRobot's pi0 with Target-Agnostic Guidance at every Euler denoising step.

Inference evaluates the velocity on the real observation (cond) and on a target-agnostic one
(uncond: guided cameras replaced, wrist kept) and integrates ``v_u + w (v_c - v_u)``. It is one
batch of 2B through the prefix and the expert; cameras that are not guided are embedded once and
shared by both branches, and static uncond images (background, black) are embedded once per
episode and cached. Training is pi0's own loss: the counterfactual swap is a processor step.
"""

from __future__ import annotations

import builtins
import logging
from pathlib import Path
from typing import Unpack

import torch
from torch import Tensor, nn

from lerobot.configs import PreTrainedConfig
from lerobot.policies.common.flow_matching import euler_integrate
from lerobot.policies.common.vla_utils import make_att_2d_masks, prepare_attention_masks_4d
from lerobot.policies.pi0.configuration_pi0 import PI0Config
from lerobot.policies.pi0.modeling_pi0 import (
    CONFIG_MAPPING,
    ActionSelectKwargs,
    PaliGemmaForConditionalGenerationWithPiGemma,
    PaliGemmaWithExpertModel,
    PI0Policy,
    PI0Pytorch,
    PiGemmaForCausalLM,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from lerobot.utils.constants import ACTION, OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS
from lerobot.utils.import_utils import require_package

from ...counterfactual import COUNTERFACTUAL_SWAP_STEP, SWAPPED_KEY, training_context
from .configuration_tag_pi0 import TAGPI0Config
from .guidance import residual_norm, tag_velocity
from .model_sizes import ModelSize
from .tokenizer import load_tokenizer
from .uncond import UncondImageSource

logger = logging.getLogger(__name__)
SAFETENSORS_FILE = "model.safetensors"


class SizedPaliGemmaWithExpertModel(PaliGemmaWithExpertModel):
    """LeRobot's PaliGemma + expert modules built from explicit shapes instead of the 2B defaults."""

    def __init__(
        self,
        size: ModelSize,
        vocab_size: int,
        precision: str = "float32",
        image_size: int = 64,
        freeze_vision_encoder: bool = False,
        train_expert_only: bool = False,
    ):
        nn.Module.__init__(self)
        self.freeze_vision_encoder = freeze_vision_encoder
        self.train_expert_only = train_expert_only
        vlm, expert, vision = size.vlm, size.expert, size.vision

        vlm_config = CONFIG_MAPPING["paligemma"](
            vision_config={
                "hidden_size": vision.hidden_size,
                "intermediate_size": vision.intermediate_size,
                "num_hidden_layers": vision.num_hidden_layers,
                "num_attention_heads": vision.num_attention_heads,
                "patch_size": vision.patch_size,
                "image_size": image_size,
                "vision_use_head": False,
            },
            text_config={
                "hidden_size": vlm.width,
                "intermediate_size": vlm.mlp_dim,
                "num_attention_heads": vlm.num_heads,
                "head_dim": vlm.head_dim,
                "num_hidden_layers": vlm.depth,
                "num_key_value_heads": vlm.num_kv_heads,
                "hidden_activation": "gelu_pytorch_tanh",
                "vocab_size": vocab_size,
            },
            # The projector maps SigLIP features to the VLM width (LeRobot fixes it at 2048).
            projection_dim=vlm.width,
            hidden_size=vlm.width,
            vocab_size=vocab_size,
            image_token_index=vocab_size,
        )
        vlm_config.text_config.dtype = "float32"
        vlm_config.text_config.use_adarms = False
        vlm_config.text_config.adarms_cond_dim = None
        vlm_config.vision_config.projector_hidden_act = "gelu_fast"
        vlm_config.vision_config.dtype = "float32"

        expert_config = CONFIG_MAPPING["gemma"](
            head_dim=expert.head_dim,
            hidden_size=expert.width,
            intermediate_size=expert.mlp_dim,
            num_attention_heads=expert.num_heads,
            num_hidden_layers=expert.depth,
            num_key_value_heads=expert.num_kv_heads,
            vocab_size=vocab_size,
            hidden_activation="gelu_pytorch_tanh",
            dtype="float32",
            use_adarms=False,
            adarms_cond_dim=None,
        )

        self.paligemma = PaliGemmaForConditionalGenerationWithPiGemma(config=vlm_config)
        self.gemma_expert = PiGemmaForCausalLM(config=expert_config)
        self.gemma_expert.model.embed_tokens = None
        self.to_bfloat16_for_selected_params(precision)
        self._set_requires_grad()


class TAGPI0Pytorch(PI0Pytorch):
    """pi0's flow-matching model plus a guided sampler; the full size is LeRobot's model unchanged."""

    def __init__(self, config: TAGPI0Config, rtc_processor: RTCProcessor | None = None):
        size = config.size
        if size is None:
            super().__init__(config, rtc_processor=rtc_processor)
            self.last_guidance_residual_norms = None
            return
        # PI0Pytorch.__init__ always builds the 2B shapes, so a small size assembles the same modules.
        nn.Module.__init__(self)
        self.last_guidance_residual_norms = None
        self.config = config
        self.rtc_processor = rtc_processor
        if config.image_resolution[0] != config.image_resolution[1]:
            raise ValueError(f"PaliGemma expects square images, got image_resolution={config.image_resolution}")
        self.paligemma_with_expert = SizedPaliGemmaWithExpertModel(
            size,
            vocab_size=len(load_tokenizer(config.resolved_tokenizer_name)),
            precision=config.dtype,
            image_size=config.image_resolution[0],
            freeze_vision_encoder=config.freeze_vision_encoder,
            train_expert_only=config.train_expert_only,
        )
        width = size.expert.width
        self.action_in_proj = nn.Linear(config.max_action_dim, width)
        self.action_out_proj = nn.Linear(width, config.max_action_dim)
        self.state_proj = nn.Linear(config.max_state_dim, width)
        self.action_time_mlp_in = nn.Linear(2 * width, width)
        self.action_time_mlp_out = nn.Linear(width, width)
        self.gradient_checkpointing_enabled = False
        if config.compile_model:
            torch.set_float32_matmul_precision("high")
            self.sample_actions = torch.compile(self.sample_actions, mode=config.compile_mode)
            self.forward = torch.compile(self.forward, mode=config.compile_mode)

    def embed_images(self, images: list[Tensor]) -> list[Tensor]:
        return [self.paligemma_with_expert.embed_image(img) for img in images]

    def embed_prefix_from_image_embeddings(
        self, img_embs: list[Tensor], img_masks: list[Tensor], lang_tokens: Tensor, lang_masks: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``embed_prefix`` with the SigLIP embeddings already computed (so they can be shared or cached)."""
        embs, pad_masks = [], []
        for img_emb, img_mask in zip(img_embs, img_masks, strict=True):
            bsize, num_img_embs = img_emb.shape[:2]
            embs.append(img_emb)
            pad_masks.append(img_mask[:, None].expand(bsize, num_img_embs))
        embs.append(self.paligemma_with_expert.embed_language_tokens(lang_tokens))
        pad_masks.append(lang_masks)
        embs = torch.cat(embs, dim=1)
        pad_masks = torch.cat(pad_masks, dim=1)
        # Images and language attend to each other bidirectionally (all zeros in pi0's att mask).
        att_masks = torch.zeros(pad_masks.shape, dtype=torch.bool, device=pad_masks.device)
        return embs, pad_masks, att_masks

    @torch.no_grad()
    def sample_actions_guided(
        self,
        cond_img_embs: list[Tensor],
        uncond_img_embs: list[Tensor],
        img_masks: list[Tensor],
        lang_tokens: Tensor,
        lang_masks: Tensor,
        state: Tensor,
        guidance_scale: float,
        noise: Tensor | None = None,
        num_steps: int | None = None,
        **kwargs: Unpack[ActionSelectKwargs],
    ) -> Tensor:
        """Euler integration of ``v_u + w (v_c - v_u)``, both branches as one batch of 2B."""
        num_steps = num_steps or self.config.num_inference_steps
        bsize = state.shape[0]
        if noise is None:
            noise = self.sample_noise((bsize, self.config.chunk_size, self.config.max_action_dim), state.device)

        def two(x: Tensor) -> Tensor:
            return torch.cat([x, x], dim=0)

        img_embs = [
            torch.cat([c.expand(bsize, -1, -1), u.expand(bsize, -1, -1)], dim=0)
            for c, u in zip(cond_img_embs, uncond_img_embs, strict=True)
        ]
        prefix_embs, prefix_pad_masks, prefix_att_masks = self.embed_prefix_from_image_embeddings(
            img_embs, [two(m) for m in img_masks], two(lang_tokens), two(lang_masks)
        )
        prefix_att_2d_masks_4d = prepare_attention_masks_4d(make_att_2d_masks(prefix_pad_masks, prefix_att_masks))
        prefix_position_ids = torch.cumsum(prefix_pad_masks, dim=1) - 1
        self.paligemma_with_expert.paligemma.model.language_model.config._attn_implementation = "eager"  # noqa: SLF001
        _, past_key_values = self.paligemma_with_expert.forward(
            attention_mask=prefix_att_2d_masks_4d,
            position_ids=prefix_position_ids,
            past_key_values=None,
            inputs_embeds=[prefix_embs, None],
            use_cache=True,
        )
        state2 = two(state)
        norms: list[Tensor] = []

        def guided_velocity(x_t: Tensor, timestep: Tensor) -> Tensor:
            v = self.denoise_step(state2, prefix_pad_masks, past_key_values, two(x_t), two(timestep))
            v_cond, v_uncond = v[:bsize], v[bsize:]
            norms.append(residual_norm(v_cond, v_uncond))
            return tag_velocity(v_cond, v_uncond, guidance_scale)

        actions = euler_integrate(
            guided_velocity,
            noise,
            num_steps,
            rtc_processor=self.rtc_processor,
            rtc_enabled=self._rtc_enabled(),
            inference_delay=kwargs.get("inference_delay"),
            prev_chunk_left_over=kwargs.get("prev_chunk_left_over"),
            execution_horizon=kwargs.get("execution_horizon"),
        )
        self.last_guidance_residual_norms = torch.stack(norms)
        return actions


class TAGPI0Policy(PI0Policy):
    """pi0 with Target-Agnostic Guidance (TAG). See :class:`TAGPI0Config` for the knobs."""

    config_class = TAGPI0Config
    name = "tag_pi0"

    def __init__(self, config: TAGPI0Config, **kwargs):
        # PI0Policy.__init__ hard-wires PI0Pytorch; this is the same sequence with TAGPI0Pytorch.
        require_package("transformers", extra="pi")
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        dataset_meta = getattr(config, "_runtime_dataset_meta", None)  # set by LeRobot's make_policy
        if dataset_meta is not None:
            # This run's swap settings and dataset, for a swap step loaded from an earlier run's checkpoint.
            training_context.register(training_context.TrainingContext(
                Path(dataset_meta.root), config.counterfactual_prob,
                tuple(config.guided_camera_keys) if config.image_features else (),
                repo_id=getattr(dataset_meta, "repo_id", None)))
        self._uncond_source = UncondImageSource(config)
        # (mode, camera) -> (the uncond image, its SigLIP embedding), for the static modes.
        self._static_uncond_cache: dict[tuple[str, str], tuple[Tensor, Tensor]] = {}
        self.init_rtc_processor()
        self.model = TAGPI0Pytorch(config, rtc_processor=self.rtc_processor)
        if config.gradient_checkpointing:
            self.model.gradient_checkpointing_enable()
        self.model.to(config.device)
        self.reset()

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """pi0's training loss; refuses batches that skipped the counterfactual swap.

        ``lerobot-train --policy.pretrained_path=<pi0 checkpoint>`` loads that checkpoint's
        preprocessor, which has no swap step: training would silently run without the calibration.
        """
        if self.training and self.config.counterfactual_prob > 0 and SWAPPED_KEY not in batch:
            raise ValueError(
                f"counterfactual_prob={self.config.counterfactual_prob}, but this training batch went through no "
                f"{COUNTERFACTUAL_SWAP_STEP} step: the preprocessor came from a checkpoint without it (a pi0 "
                "checkpoint such as lerobot/pi0_base). Convert the checkpoint first, then train from the converted "
                "one: python -m lerobot_tag.policies.tag_pi0.convert --pretrained_path=<checkpoint> "
                "--output_dir=<dir>, then lerobot-train --policy.path=<dir> ... (or --policy.counterfactual_prob=0)."
            )
        return super().forward(batch, reduction=reduction)

    def reset(self):
        """Clear the action queue and the per-episode uncond embeddings."""
        super().reset()
        if hasattr(self, "_static_uncond_cache"):
            self._static_uncond_cache.clear()

    @property
    def guidance_residual_norms(self) -> Tensor | None:
        """``||v_c - v_u||`` per Euler step and sample, (num_steps, B), of the last guided chunk."""
        return self.model.last_guidance_residual_norms

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Unpack[ActionSelectKwargs]) -> Tensor:
        if self.config.guidance_scale == 1.0:
            # v_u + 1 (v_c - v_u) = v_c: plain pi0, the uncond branch is not computed.
            self.model.last_guidance_residual_norms = None
            return super().predict_action_chunk(batch, **kwargs)
        self.eval()
        camera_keys = [k for k in self.config.image_features if k in batch]
        guided = [k for k in camera_keys if k in set(self.config.guided_camera_keys)]
        if not guided:
            raise ValueError(
                f"guidance_scale={self.config.guidance_scale} but none of the guided cameras "
                f"{self.config.guided_camera_keys} is in the batch; set --policy.guidance_scale=1 to run plain pi0."
            )
        images, img_masks = self._preprocess_images(batch)
        cond_embs = self.model.embed_images(images)
        uncond_embs = list(cond_embs)  # wrist (and any unguided or empty camera) is shared by both branches
        guided_embs = self._uncond_embeddings(batch, guided)
        for key, emb in guided_embs.items():
            uncond_embs[camera_keys.index(key)] = emb

        state = self.prepare_state(batch)
        actions = self.model.sample_actions_guided(
            cond_embs,
            uncond_embs,
            img_masks,
            batch[OBS_LANGUAGE_TOKENS],
            batch[OBS_LANGUAGE_ATTENTION_MASK],
            state,
            self.config.guidance_scale,
            **kwargs,
        )
        return actions[:, :, : self.config.output_features[ACTION].shape[0]]

    def _uncond_embeddings(self, batch: dict[str, Tensor], guided: list[str]) -> dict[str, Tensor]:
        """SigLIP embeddings of the uncond images; static ones come from the per-episode cache.

        ``guided`` is in ``image_features`` order, as ``_preprocess_images`` returns images.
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
            # LeRobot's own preprocessing (resize with pad, [-1, 1]) on a batch holding only these cameras.
            images, _ = self._preprocess_images(todo)
            for (key, image), emb in zip(todo.items(), self.model.embed_images(images[: len(todo)]), strict=True):
                embs[key] = emb
                if mode.is_static:
                    self._static_uncond_cache[(mode.value, key)] = (image.clone(), emb)
        return embs

    @classmethod
    def from_pretrained(
        cls: builtins.type[TAGPI0Policy],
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
    ) -> TAGPI0Policy:
        """Load a tag_pi0 or a plain pi0 checkpoint (e.g. ``lerobot/pi0_base``); weights must load.

        Unlike ``PI0Policy.from_pretrained``, a missing weights file is an error, not random weights.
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
        if config is None:
            config = PreTrainedConfig.from_pretrained(pretrained_name_or_path, **hub_kwargs)
        if not isinstance(config, TAGPI0Config):
            if not isinstance(config, PI0Config):
                raise ValueError(
                    f"{pretrained_name_or_path} holds a {config.type!r} policy; tag_pi0 loads tag_pi0 and pi0 checkpoints."
                )
            config = TAGPI0Config.from_pi0_config(config)
        weights = _resolve_weights_file(pretrained_name_or_path, hub_kwargs)
        policy = cls(config, **kwargs)
        from safetensors.torch import load_file

        state_dict = policy._fix_pytorch_state_dict_keys(load_file(weights), policy.config)
        state_dict = {k if k.startswith("model.") else f"model.{k}": v for k, v in state_dict.items()}
        missing, unexpected = policy.load_state_dict(state_dict, strict=False)
        missing = _untied(policy, missing, loaded=state_dict.keys())
        if missing or unexpected:
            message = (
                f"checkpoint {pretrained_name_or_path} does not match tag_pi0 (model_size={config.model_size}): "
                f"{len(missing)} missing keys {missing[:5]}, {len(unexpected)} unexpected keys {unexpected[:5]}. "
                "Check --policy.model_size."
            )
            if strict:
                raise ValueError(message)
            logger.warning(message)
        policy.to(config.device)
        policy.eval()
        return policy

    def generate_model_card(self, dataset_repo_id, model_type, license, tags, cfg=None, dataset_meta=None):
        """LeRobot's model card, naming TAG and its settings."""
        from .model_card import add_tag_section

        card = super().generate_model_card(
            dataset_repo_id, model_type, license, [*(tags or []), "tag", "pi0"], cfg=cfg, dataset_meta=dataset_meta
        )
        return add_tag_section(card, self.config)


def _resolve_weights_file(pretrained_name_or_path: str | Path, hub_kwargs: dict) -> str:
    path = Path(pretrained_name_or_path)
    if path.is_dir():
        weights = path / SAFETENSORS_FILE
        if not weights.is_file():
            raise FileNotFoundError(f"{weights} not found: {path} is not a saved policy (no {SAFETENSORS_FILE}).")
        return str(weights)
    from huggingface_hub import hf_hub_download

    try:
        return hf_hub_download(
            repo_id=str(pretrained_name_or_path),
            filename=SAFETENSORS_FILE,
            **{k: v for k, v in hub_kwargs.items() if k != "resume_download"},
        )
    except Exception as e:
        raise FileNotFoundError(
            f"could not get {SAFETENSORS_FILE} of {pretrained_name_or_path!r} ({type(e).__name__}: {e}). "
            "Give a local checkpoint directory, or check the repo id and your connection."
        ) from e


def _untied(module: nn.Module, missing: list[str], loaded) -> list[str]:
    """Missing keys that matter: not tied aliases of loaded tensors (safetensors stores shared tensors
    once) and not the language-model heads, which pi0 never uses (openpi conversions drop them)."""
    loaded = set(loaded)
    tensors = module.state_dict(keep_vars=True)
    loaded_ptrs = {tensors[k].data_ptr() for k in loaded if k in tensors}
    return [
        k for k in missing if tensors[k].data_ptr() not in loaded_ptrs and not k.endswith("lm_head.weight")
    ]
