"""Stage 3: video tracking with SAM 2 (transformers ``Sam2VideoModel``).

Each box becomes its own tracked object (the paper's multi-target rule); the per-object masks are
merged by union. Dilation is applied by the pipeline (``masks.dilate``) so that every tracker gets it.
"""

from __future__ import annotations

import numpy as np


class Sam2VideoTracker:
    def __init__(self, model: str, device: str = "cpu"):
        from transformers import Sam2VideoModel, Sam2VideoProcessor

        from .loading import load_pretrained

        self.device = device
        self.processor = load_pretrained(Sam2VideoProcessor, model, "tracker")
        self.model = load_pretrained(Sam2VideoModel, model, "tracker").to(device).eval()

    def track(self, frames: np.ndarray, boxes: np.ndarray, prompt_frame: int = 0) -> np.ndarray:
        import torch

        frames = np.asarray(frames)
        t, h, w = frames.shape[:3]
        merged = np.zeros((t, h, w), dtype=bool)
        boxes = np.asarray(boxes, dtype=np.float32).reshape(-1, 4)
        if len(boxes) == 0:
            return merged
        if not 0 <= prompt_frame < t:
            raise ValueError(f"prompt_frame {prompt_frame} is outside the episode's {t} frames")
        with torch.inference_mode():
            # Processed frames stay in host memory (a long episode at 1024 px would fill a GPU);
            # each frame moves to the device when the model reaches it.
            session = self.processor.init_video_session(
                video=list(frames), inference_device=self.device, video_storage_device="cpu"
            )
            self.processor.add_inputs_to_inference_session(
                inference_session=session,
                frame_idx=prompt_frame,
                obj_ids=list(range(1, len(boxes) + 1)),
                input_boxes=[[b.tolist() for b in boxes]],
            )
            directions = [False] + ([True] if prompt_frame > 0 else [])
            for reverse in directions:
                for out in self.model.propagate_in_video_iterator(
                    inference_session=session, start_frame_idx=prompt_frame, reverse=reverse
                ):
                    masks = self.processor.post_process_masks([out.pred_masks], original_sizes=[[h, w]], binarize=True)[
                        0
                    ]
                    merged[out.frame_idx] |= masks.reshape(-1, h, w).any(dim=0).cpu().numpy()
        return merged
