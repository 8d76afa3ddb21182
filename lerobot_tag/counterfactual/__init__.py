"""Counterfactual (target-agnostic) data: the training-time swap step."""

from .swap import COUNTERFACTUAL_SWAP_STEP, SWAPPED_KEY, CounterfactualSwapProcessorStep

__all__ = ["COUNTERFACTUAL_SWAP_STEP", "SWAPPED_KEY", "CounterfactualSwapProcessorStep"]
