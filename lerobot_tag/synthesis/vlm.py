"""One shared Qwen3-VL instance for target parsing and verification (loaded once, asked many times)."""

from __future__ import annotations

import numpy as np


class QwenVLM:
    """Greedy chat generation with ``Qwen3VLForConditionalGeneration`` over a few RGB images."""

    def __init__(self, model: str, device: str = "cpu", max_new_tokens: int = 64):
        import torch
        from transformers import AutoProcessor, Qwen3VLForConditionalGeneration

        from .loading import load_pretrained

        self.device = device
        self.max_new_tokens = max_new_tokens
        dtype = torch.bfloat16 if device.startswith("cuda") else torch.float32
        self.processor = load_pretrained(AutoProcessor, model, "vlm")
        self.model = load_pretrained(Qwen3VLForConditionalGeneration, model, "vlm", dtype=dtype).to(device).eval()

    def ask(self, images: list[np.ndarray], prompt: str, max_new_tokens: int | None = None) -> str:
        import torch
        from PIL import Image

        content = [{"type": "image"} for _ in images] + [{"type": "text", "text": prompt}]
        text = self.processor.apply_chat_template(
            [{"role": "user", "content": content}], add_generation_prompt=True, tokenize=False
        )
        inputs = self.processor(
            text=[text],
            images=[Image.fromarray(np.asarray(im, dtype=np.uint8)) for im in images] or None,
            return_tensors="pt",
        ).to(self.device)
        with torch.inference_mode():
            out = self.model.generate(**inputs, max_new_tokens=max_new_tokens or self.max_new_tokens, do_sample=False)
        new_tokens = out[:, inputs["input_ids"].shape[1] :]
        return self.processor.batch_decode(new_tokens, skip_special_tokens=True)[0].strip()
