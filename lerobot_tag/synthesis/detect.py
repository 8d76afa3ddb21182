"""Stage 2: open-vocabulary detection with the paper's threshold schedule and area rejection."""

from __future__ import annotations

import numpy as np

from .components import Detections

# Paper, supplement "Dynamic Detection and Area-Constrained Masking".
INITIAL_THRESHOLD = 0.35
THRESHOLD_STEP = 0.05
MAX_AREA_FRACTION = 0.15


def threshold_schedule(
    initial: float = INITIAL_THRESHOLD, step: float = THRESHOLD_STEP, attempts: int = 3
) -> list[float]:
    """Box thresholds per attempt: ``initial`` raised by ``step`` on each retry (0.35, 0.40, 0.45)."""
    if attempts < 1:
        raise ValueError(f"max_attempts must be >= 1, got {attempts}")
    if not 0.0 < initial < 1.0:
        raise ValueError(f"detection threshold must lie in (0, 1), got {initial}")
    return [round(min(initial + i * step, 0.99), 4) for i in range(attempts)]


def box_area_fraction(boxes: np.ndarray, height: int, width: int) -> float:
    """Total area of the boxes (clipped to the frame) over the frame area.

    The paper sums box areas; overlapping boxes count twice, which only makes rejection stricter.
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if len(b) == 0:
        return 0.0
    x0 = np.clip(b[:, 0], 0, width)
    x1 = np.clip(b[:, 2], 0, width)
    y0 = np.clip(b[:, 1], 0, height)
    y1 = np.clip(b[:, 3], 0, height)
    area = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    return float(area.sum() / (height * width))


def format_phrases(phrases: list[str]) -> str:
    """Grounding DINO's text prompt: lower-case phrases each ended by a period (``"red cube . bowl ."``)."""
    cleaned = [p.strip().strip(".").strip().lower() for p in phrases]
    cleaned = [p for p in cleaned if p]
    if not cleaned:
        raise ValueError("detection needs at least one non-empty phrase")
    return " ".join(f"{p} ." for p in cleaned)


class GroundingDinoDetector:
    """Grounding DINO through transformers (``GroundingDinoForObjectDetection``).

    ``model`` is a hub id or a local directory holding the model and its processor.
    """

    def __init__(self, model: str, device: str = "cpu", text_threshold: float = 0.25):
        from transformers import AutoProcessor, GroundingDinoForObjectDetection

        from .loading import load_pretrained

        self.device = device
        self.text_threshold = text_threshold
        self.processor = load_pretrained(AutoProcessor, model, "detector")
        self.model = load_pretrained(GroundingDinoForObjectDetection, model, "detector").to(device).eval()

    def detect(self, image: np.ndarray, phrases: list[str], threshold: float) -> Detections:
        import torch
        from PIL import Image

        text = format_phrases(phrases)
        h, w = image.shape[:2]
        inputs = self.processor(images=Image.fromarray(image), text=text, return_tensors="pt").to(self.device)
        with torch.inference_mode():
            outputs = self.model(**inputs)
        result = self.processor.post_process_grounded_object_detection(
            outputs,
            inputs["input_ids"],
            threshold=threshold,
            text_threshold=self.text_threshold,
            target_sizes=[(h, w)],
        )[0]
        return Detections(
            boxes=result["boxes"].detach().cpu().numpy().astype(np.float32).reshape(-1, 4),
            scores=result["scores"].detach().cpu().numpy().astype(np.float32),
            labels=[str(x) for x in result.get("text_labels", result.get("labels", []))],
        )
