"""The target-agnostic images of the uncond branch, one per guided camera, for every ``UncondMode``.

Images are LeRobot camera tensors (B, 3, H, W) in [0, 1], before the policy's own resizing and scaling.
Static modes (background, black) may return a single image (1, 3, H, W) shared by the batch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor

from .. import naming
from .config import TAGConfigMixin, UncondMode

MASK_FILL = {UncondMode.GRAY_MASK: 0.5, UncondMode.BLACK_MASK: 0.0}


class UncondImageSource:
    """Makes the uncond image of a guided camera from the observation (or a configured file).

    It reads ``uncond_mode`` and ``background_images`` from the config at every call, so changing
    them on a loaded policy (a sweep over modes) takes effect at once.
    """

    def __init__(self, config: TAGConfigMixin):
        self.config = config
        self._loaded_files: dict[str, tuple[str, Tensor]] = {}

    @property
    def mode(self) -> UncondMode:
        return self.config.uncond

    def __call__(self, batch: dict[str, Tensor], camera: str) -> Tensor:
        image = batch[camera]
        if self.mode is UncondMode.BLACK:
            return torch.zeros_like(image[:1])
        if self.mode is UncondMode.BACKGROUND:
            return self._background(batch, camera)
        if self.mode is UncondMode.ERASE:
            return self._stream(batch, camera, naming.Stream.ERASED)
        mask = self._stream(batch, camera, naming.Stream.TARGET_MASK)
        target = mask.amax(dim=1, keepdim=True) > naming.MASK_THRESHOLD
        return torch.where(target, torch.full_like(image, MASK_FILL[self.mode]), image)

    def _stream(self, batch: dict[str, Tensor], camera: str, stream: naming.Stream) -> Tensor:
        key = naming.stream_key(camera, stream)
        if key not in batch:
            flag = {naming.Stream.ERASED: "erased", naming.Stream.TARGET_MASK: "target_mask"}[stream]
            raise ValueError(
                f"uncond_mode={self.mode.value!r} needs the observation key {key!r}, which is missing. The "
                f"built-in envs (tag_clutter, tag_libero) render it with --env.{flag}=true; datasets get it from "
                f"lerobot-tag-record or lerobot-tag-synthesize. Or use --policy.uncond_mode=black, which needs nothing."
            )
        value, image = batch[key], batch[camera]
        # A mask may be one channel (it is read through amax over channels); an image must match the camera's.
        channels = (1, image.shape[1]) if stream is naming.Stream.TARGET_MASK else (image.shape[1],)
        if value.ndim != 4 or value.shape[0] != image.shape[0] or value.shape[2:] != image.shape[2:]:
            raise ValueError(
                f"{key} has shape {tuple(value.shape)}; expected (B, C, H, W) matching {camera} {tuple(image.shape)}."
            )
        if value.shape[1] not in channels:
            raise ValueError(
                f"{key} has {value.shape[1]} channels; {camera} has {image.shape[1]}, and the stream must have "
                f"{' or '.join(map(str, channels))} (store it as an RGB image, like the camera)."
            )
        return value.to(image.dtype)

    def _background(self, batch: dict[str, Tensor], camera: str) -> Tensor:
        key = naming.background_key(camera)
        if key in batch:
            return self._stream(batch, camera, naming.Stream.BACKGROUND)
        files = {naming.camera_key(k): v for k, v in self.config.background_images.items()}
        if camera in files:
            return self._background_file(camera, files[camera], batch[camera])
        raise ValueError(
            f"uncond_mode='background' needs a background image for camera {camera!r}. Provide the observation "
            f"key {key!r} (the built-in envs render it with --env.background=true), or a file per camera with "
            f'--policy.background_images=\'{{"{naming.camera_name(camera)}": "/path/to/background.png"}}\', '
            f"or use --policy.uncond_mode=black, which needs nothing."
        )

    def _background_file(self, camera: str, file: str, like: Tensor) -> Tensor:
        if self._loaded_files.get(camera, (None,))[0] != file:
            path = Path(file).expanduser()
            if not path.is_file():
                raise FileNotFoundError(
                    f"background image for {camera!r} not found: {path}. Fix --policy.background_images."
                )
            from PIL import Image

            with Image.open(path) as im:
                array = np.asarray(im.convert("RGB"), dtype=np.float32) / 255.0
            self._loaded_files[camera] = (file, torch.from_numpy(array).permute(2, 0, 1)[None])
        image = self._loaded_files[camera][1].to(device=like.device, dtype=like.dtype)
        if image.shape[2:] != like.shape[2:]:
            image = F.interpolate(image, size=like.shape[2:], mode="bilinear", antialias=True, align_corners=False)
        return image
