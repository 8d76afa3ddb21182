"""A small flow-matching policy, the base of ``tag_toy`` (as pi0 is tag_pi0's): no TAG in it.

The prefix is each camera's patch embeddings, the instruction's words and a state token, run once
through a self-attention layer; a denoising step embeds the noisy chunk with its time and
cross-attends to that prefix. Sampling is LeRobot's shared Euler loop (with RTC, as pi0's).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim.optimizers import AdamWConfig
from lerobot.policies.common.flow_matching import euler_integrate
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.policies.rtc.configuration_rtc import RTCConfig
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from lerobot.utils.constants import ACTION, OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS, OBS_STATE

from lerobot_tag.policies.common.tokenizer import TINY_TOKENIZER_NAME, load_tokenizer


@PreTrainedConfig.register_subclass("toy_flow")
@dataclass
class ToyFlowConfig(PreTrainedConfig):
    chunk_size: int = 8
    n_action_steps: int = 8
    max_state_dim: int = 8
    max_action_dim: int = 8
    num_steps: int = 10
    width: int = 32
    heads: int = 4
    patch_size: int = 16
    tokenizer_max_length: int = 16
    rtc_config: RTCConfig | None = None
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    def validate_features(self) -> None:
        if not self.image_features:
            raise ValueError("toy_flow needs at least one camera")

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(lr=1e-3)

    def get_scheduler_preset(self):
        return None

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None


class ToyFlowModel(nn.Module):
    def __init__(self, config: ToyFlowConfig, rtc_processor: RTCProcessor | None = None):
        super().__init__()
        self.config, self.rtc_processor = config, rtc_processor
        w = config.width
        self.patches = nn.Conv2d(3, w, config.patch_size, stride=config.patch_size)
        self.words = nn.Embedding(len(load_tokenizer(TINY_TOKENIZER_NAME)), w)
        self.state_in = nn.Linear(config.max_state_dim, w)
        self.prefix_attn = nn.MultiheadAttention(w, config.heads, batch_first=True)
        self.action_in = nn.Linear(config.max_action_dim + 1, w)
        self.cross_attn = nn.MultiheadAttention(w, config.heads, batch_first=True)
        self.action_out = nn.Linear(w, config.max_action_dim)

    def sample_noise(self, shape, device) -> Tensor:
        return torch.randn(shape, device=device)

    def _rtc_enabled(self) -> bool:
        return self.config.rtc_config is not None and self.config.rtc_config.enabled

    def embed_image(self, image: Tensor) -> Tensor:
        return self.patches(image).flatten(2).transpose(1, 2)

    def run_prefix(self, img_embs, img_masks, tokens, masks, state) -> tuple[Tensor, Tensor]:
        """(prefix tokens after self-attention, their pad mask)."""
        embs = torch.cat([*img_embs, self.words(tokens), self.state_in(state)[:, None]], dim=1)
        pads = [m[:, None].expand(-1, e.shape[1]) for e, m in zip(img_embs, img_masks, strict=True)]
        pad = torch.cat([*pads, masks.bool(), torch.ones_like(masks[:, :1], dtype=torch.bool)], dim=1)
        out, _ = self.prefix_attn(embs, embs, embs, key_padding_mask=~pad, need_weights=False)
        return embs + out, pad

    def denoise_step(self, prefix: Tensor, pad: Tensor, x_t: Tensor, timestep: Tensor) -> Tensor:
        time = timestep[:, None, None].expand(-1, x_t.shape[1], 1).to(x_t.dtype)
        query = self.action_in(torch.cat([x_t, time], dim=-1))
        out, _ = self.cross_attn(query, prefix, prefix, key_padding_mask=~pad, need_weights=False)
        return self.action_out(query + out)

    def sample_actions(self, images, img_masks, tokens, masks, state, noise=None, **kwargs) -> Tensor:
        if noise is None:
            shape = (state.shape[0], self.config.chunk_size, self.config.max_action_dim)
            noise = self.sample_noise(shape, state.device)
        prefix, pad = self.run_prefix([self.embed_image(i) for i in images], img_masks, tokens, masks, state)
        return euler_integrate(
            lambda x_t, t: self.denoise_step(prefix, pad, x_t, t),
            noise,
            self.config.num_steps,
            rtc_processor=self.rtc_processor,
            rtc_enabled=self._rtc_enabled(),
            inference_delay=kwargs.get("inference_delay"),
            prev_chunk_left_over=kwargs.get("prev_chunk_left_over"),
            execution_horizon=kwargs.get("execution_horizon"),
        )

    def forward(self, images, img_masks, tokens, masks, state, actions) -> Tensor:
        """The flow-matching loss: the velocity from noise to actions at a uniform time."""
        noise = self.sample_noise(actions.shape, actions.device)
        t = torch.rand(actions.shape[0], device=actions.device)
        x_t = t[:, None, None] * noise + (1 - t[:, None, None]) * actions
        prefix, pad = self.run_prefix([self.embed_image(i) for i in images], img_masks, tokens, masks, state)
        return F.mse_loss(self.denoise_step(prefix, pad, x_t, t), noise - actions)


class ToyFlowPolicy(PreTrainedPolicy):
    config_class = ToyFlowConfig
    name = "toy_flow"

    def __init__(self, config: ToyFlowConfig, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.rtc_processor = RTCProcessor(config.rtc_config) if config.rtc_config is not None else None
        self.model = ToyFlowModel(config, rtc_processor=self.rtc_processor)
        self.model.to(config.device)
        self.reset()

    def reset(self) -> None:
        self._queue: deque[Tensor] = deque(maxlen=self.config.n_action_steps)

    def get_optim_params(self):
        return self.parameters()

    def prepare_images(self, batch: dict[str, Tensor]) -> tuple[list[Tensor], list[Tensor]]:
        keys = [k for k in self.config.image_features if k in batch]
        images = [batch[k] * 2 - 1 for k in keys]
        return images, [torch.ones(i.shape[0], dtype=torch.bool, device=i.device) for i in images]

    def prepare_state(self, batch: dict[str, Tensor]) -> Tensor:
        state = batch[OBS_STATE]
        return F.pad(state, (0, self.config.max_state_dim - state.shape[-1]))

    def _inputs(self, batch):
        images, masks = self.prepare_images(batch)
        return images, masks, batch[OBS_LANGUAGE_TOKENS], batch[OBS_LANGUAGE_ATTENTION_MASK], self.prepare_state(batch)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], noise: Tensor | None = None, **kwargs) -> Tensor:
        actions = self.model.sample_actions(*self._inputs(batch), noise=noise, **kwargs)
        return actions[:, :, : self.config.output_features[ACTION].shape[0]]

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None, **kwargs) -> Tensor:
        if not self._queue:
            chunk = self.predict_action_chunk(batch, noise=noise, **kwargs)[:, : self.config.n_action_steps]
            self._queue.extend(chunk.transpose(0, 1))
        return self._queue.popleft()

    def forward(self, batch: dict[str, Tensor], **kwargs) -> tuple[Tensor, dict]:
        actions = batch[ACTION]
        actions = F.pad(actions, (0, self.config.max_action_dim - actions.shape[-1]))
        loss = self.model(*self._inputs(batch), actions)
        return loss, {"loss": loss.item()}
