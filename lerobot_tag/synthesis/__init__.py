"""Counterfactual synthesis for real-robot LeRobotDatasets (the paper's pipeline, supplement S2).

Stages (each a swappable component, see ``components``): target parsing (Qwen3-VL + instruction
cache), detection (Grounding DINO, threshold schedule, area rejection), tracking (SAM 2 video,
5x5 dilation), inpainting (OpenCV by default; MiniMax-Remover if installed by the user) and
verification (Qwen3-VL, up to 3 attempts). ``runner.run`` applies them to a dataset resumably.
"""

from .components import Detections, Detector, Inpainter, TargetParser, Tracker, Verifier
from .config import SynthesizeConfig
from .pipeline import CounterfactualSynthesizer, PipelineSettings

__all__ = [
    "CounterfactualSynthesizer",
    "Detections",
    "Detector",
    "Inpainter",
    "PipelineSettings",
    "SynthesizeConfig",
    "TargetParser",
    "Tracker",
    "Verifier",
]
