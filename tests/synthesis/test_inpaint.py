import numpy as np
import pytest

from lerobot_tag.synthesis import inpaint
from lerobot_tag.synthesis.toy_dataset import render_episode


@pytest.mark.parametrize("name", ["telea", "ns"])
def test_opencv_backends_change_only_masked_pixels(name):
    frames, erased, masks = render_episode(2, 32, 40, seed=3)
    out = inpaint.make_inpainter(name).inpaint(frames, masks)
    assert out.shape == frames.shape and out.dtype == np.uint8
    assert (out[~masks] == frames[~masks]).all()
    # filling from the surroundings brings the target region closer to the true background

    def err(x):
        return np.abs(x[masks].astype(int) - erased[masks].astype(int)).mean()

    assert err(out) < err(frames)


def test_minimax_remover_absent_gives_the_install_instructions(monkeypatch):
    # It is never a dependency; pin "absent" so the check holds even where a user installed it.
    monkeypatch.setattr(inpaint, "minimax_remover_available", lambda: False)
    with pytest.raises(ImportError, match="no license.*--inpaint.backend=telea"):
        inpaint.make_inpainter("minimax_remover", minimax_weights="/x")


def test_backend_registry():
    with pytest.raises(ValueError, match="unknown inpainting backend 'blur'"):
        inpaint.make_inpainter("blur")

    class Copy:
        name = "copy"

        def inpaint(self, frames, masks):
            return frames.copy()

    inpaint.register_inpainter("copy", lambda **kw: Copy())
    assert "copy" in inpaint.available_backends()
    assert inpaint.make_inpainter("copy").name == "copy"
