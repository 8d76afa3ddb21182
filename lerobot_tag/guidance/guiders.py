"""Guidance variants as objects: the rule that turns the two velocities of an Euler step into one.

``--policy.guider.type=<name>`` picks one (a draccus choice, saved with the checkpoint); the shared guided
sampler calls it at every guided Euler step with the step's index and flow time, and resets it at the start
of every chunk, so a guider's state (APG's momentum) never leaks from one chunk, or episode, into the next:
diffusers also starts a guider's state afresh at step 0 of each sampling run. A guider is built once per
setting (:func:`guider_for`) and rebuilt when the config's setting changes. Which steps are guided is the
config's ``guidance_interval`` alone (the sampler computes no uncond branch outside it, so the guiders'
own ``start`` / ``stop`` stay at 0 / 1: one mechanism, not two), and w = 1 is the plain policy for every
guider.

- ``cfg`` (default): TAG's rule ``v_u + w (v_c - v_u)`` (:func:`~.rule.tag_velocity`, bit for bit), or with
  ``guidance_rescale > 0`` diffusers' ``ClassifierFreeGuidance`` with its rescale. Fits as is: the rescale's
  standard deviations are per sample over every other dimension, here the chunk's (time, action) values.
- ``apg``: diffusers' ``AdaptiveProjectedGuidance``: the update's component parallel to the conditional
  velocity is scaled by ``eta``, its norm capped at ``norm_threshold``, optionally with momentum over the
  chunk's steps. Fits: with ``norm_dim`` unset its norms and projections run over every dimension but the
  batch, i.e. over the whole chunk of one sample (an image's are over channels and pixels). diffusers makes
  the momentum buffer in ``prepare_inputs`` at step 0, which this sampler does not call: the adapter makes it
  in ``reset``, before each chunk. The paper projects against the denoised prediction; here it is
  the conditional velocity, as diffusers' pipelines pass their model output.
- ``cfg_zero_star``: diffusers' ``ClassifierFreeZeroStarGuidance``: the uncond velocity scaled per sample by
  ``<v_c, v_u> / |v_u|^2`` (over the flattened chunk) and the first ``zero_init_steps`` velocities zeroed.
  Made for flow matching and fits: its step index is the Euler step (t from 1, noise, to 0), as in diffusers'
  flow pipelines, so the zeroed steps are the first, noisiest ones.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import draccus
from torch import Tensor

from .rule import tag_velocity


class Guider:
    """The guidance rule; ``reset`` before a chunk, ``__call__`` at each of its guided Euler steps, in order."""

    def reset(self) -> None:
        """Forget the last chunk's state."""

    def __call__(self, v_cond: Tensor, v_uncond: Tensor, scale: float, step: int, num_steps: int, t: Tensor) -> Tensor:
        raise NotImplementedError


class TAGRule(Guider):
    def __call__(self, v_cond, v_uncond, scale, step, num_steps, t):
        return tag_velocity(v_cond, v_uncond, scale)


class DiffusersGuider(Guider):
    """A diffusers guider (``forward(pred_cond, pred_uncond)``), told the scale and the step before each call."""

    def __init__(self, guider):
        self.guider = guider

    def reset(self) -> None:
        momentum = getattr(self.guider, "adaptive_projected_guidance_momentum", None)
        if momentum is not None:  # APG: what its prepare_inputs does at step 0
            from diffusers.guiders.adaptive_projected_guidance import MomentumBuffer

            self.guider.momentum_buffer = MomentumBuffer(momentum)

    def __call__(self, v_cond, v_uncond, scale, step, num_steps, t):
        self.guider.guidance_scale = scale  # the config's w, which a live policy may change between chunks
        self.guider.set_state(step, num_steps, t)
        return self.guider.forward(v_cond, v_uncond).pred


@dataclass
class GuiderConfig(draccus.ChoiceRegistry):
    """The guidance rule of the guided Euler steps (``--policy.guider.type=...``)."""

    def build(self) -> Guider:
        raise NotImplementedError

    def validate(self) -> None:
        """A clear error for a bad setting (called with the other TAG fields)."""

    @property
    def type(self) -> str:
        return self.get_choice_name(self.__class__)


def _finite(name: str, value: float, low: float = 0.0) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < low:
        raise ValueError(f"--policy.guider.{name}={value!r}: use a finite number >= {low:g}.")


@GuiderConfig.register_subclass("cfg")
@dataclass
class CFGConfig(GuiderConfig):
    # Rescale the guided velocity's standard deviation towards the conditional one (0: TAG's rule, bit for bit).
    guidance_rescale: float = 0.0

    def validate(self) -> None:
        _finite("guidance_rescale", self.guidance_rescale)
        if self.guidance_rescale > 1:
            raise ValueError(f"--policy.guider.guidance_rescale={self.guidance_rescale}: use 0 to 1.")

    def build(self) -> Guider:
        if self.guidance_rescale == 0:
            return TAGRule()
        from diffusers.guiders import ClassifierFreeGuidance

        return DiffusersGuider(ClassifierFreeGuidance(guidance_rescale=self.guidance_rescale))


@GuiderConfig.register_subclass("apg")
@dataclass
class APGConfig(GuiderConfig):
    # The weight of the update's component parallel to the conditional velocity (1: CFG, 0: only orthogonal).
    eta: float = 1.0
    # Cap on the update's norm over the chunk (0: no cap; diffusers' default for images is 15).
    norm_threshold: float = 0.0
    # Momentum of the update over the chunk's Euler steps (None: none; the APG paper uses -0.5 for images).
    momentum: float | None = None
    # Rescale as in cfg (0: none).
    guidance_rescale: float = 0.0

    def validate(self) -> None:
        _finite("eta", self.eta)
        _finite("norm_threshold", self.norm_threshold)
        _finite("guidance_rescale", self.guidance_rescale)
        if self.momentum is not None and not (math.isfinite(self.momentum) and abs(self.momentum) < 1):
            raise ValueError(f"--policy.guider.momentum={self.momentum}: use a number in (-1, 1), or leave it unset.")

    def build(self) -> Guider:
        from diffusers.guiders import AdaptiveProjectedGuidance

        guider = AdaptiveProjectedGuidance(
            adaptive_projected_guidance_momentum=self.momentum,
            adaptive_projected_guidance_rescale=self.norm_threshold,
            eta=self.eta,
            guidance_rescale=self.guidance_rescale,
        )
        return DiffusersGuider(guider)


@GuiderConfig.register_subclass("cfg_zero_star")
@dataclass
class CFGZeroStarConfig(GuiderConfig):
    # The first Euler steps whose velocity is zeroed (the noisiest ones).
    zero_init_steps: int = 1
    # Rescale as in cfg (0: none).
    guidance_rescale: float = 0.0

    def validate(self) -> None:
        if (
            isinstance(self.zero_init_steps, bool)
            or not isinstance(self.zero_init_steps, int)
            or self.zero_init_steps < 0
        ):
            raise ValueError(f"--policy.guider.zero_init_steps={self.zero_init_steps!r}: use an integer >= 0.")
        _finite("guidance_rescale", self.guidance_rescale)

    def build(self) -> Guider:
        from diffusers.guiders import ClassifierFreeZeroStarGuidance

        return DiffusersGuider(
            ClassifierFreeZeroStarGuidance(zero_init_steps=self.zero_init_steps, guidance_rescale=self.guidance_rescale)
        )


def guider_for(owner, config: GuiderConfig) -> Guider:
    """``config``'s guider, reset for a new chunk; built once per setting and kept on ``owner`` (the model)."""
    cached = owner.__dict__.get("_tag_guider")
    if cached is None or cached[0] != config:
        cached = (copy.deepcopy(config), config.build())
        owner.__dict__["_tag_guider"] = cached
    cached[1].reset()
    return cached[1]
