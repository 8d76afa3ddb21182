"""The JSON report: what each episode went through and whether it was kept.

Reports are written atomically (temporary file + rename) because resuming relies on them: an
episode counts as finished exactly when its report file exists.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write JSON so that a reader sees either the old file or the complete new one, never a torn one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2, sort_keys=False)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass
class Verdict:
    """The verifier's judgement of one synthesized result."""

    passed: bool
    target_visible: bool | None = None  # (a) the erased object (or any foreground object) is still visible
    scene_damaged: bool | None = None  # (b) robot, gripper or table destroyed / distorted
    raw: str = ""  # the verifier's raw answer, kept for auditing
    reason: str = ""


@dataclass
class AttemptRecord:
    attempt: int
    threshold: float | None  # None: masks given (--masks=dataset), nothing detected
    prompt: str
    prompt_frame: int = 0  # the frame whose boxes prompted the tracker
    num_boxes: int = 0
    box_area_fraction: float = 0.0
    mask_area_fraction: float | None = None
    outcome: str = ""  # "accepted", "no_detection", "area_rejected", "verification_failed"
    verdict: dict | None = None


@dataclass
class StreamRecord:
    """One stream (``erased`` or ``background``) of one camera."""

    camera: str
    stream: str
    prompts: list[str] = field(default_factory=list)
    mask_source: str = "detect"  # "dataset": the source's _target_mask stream (--masks=dataset)
    attempts: list[AttemptRecord] = field(default_factory=list)
    ok: bool = False
    failure: str = ""


@dataclass
class EpisodeReport:
    episode_index: int
    num_frames: int
    task: str
    target_description: str = ""
    description_from_cache: bool = False
    streams: list[StreamRecord] = field(default_factory=list)
    kept: bool = False
    drop_reason: str = ""
    output_episode_index: int | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def summarize(reports: list[dict]) -> dict:
    """Totals over episode reports (dicts as written to disk)."""
    kept = [r for r in reports if r["kept"]]
    dropped = [r for r in reports if not r["kept"]]
    return {
        "episodes": len(reports),
        "kept": len(kept),
        "dropped": len(dropped),
        "dropped_episodes": [{"episode_index": r["episode_index"], "reason": r["drop_reason"]} for r in dropped],
    }


def merge_run_reports(reports: list[dict]) -> dict:
    """One report for shards merged in the given order (as ``lerobot-edit-dataset`` merge appends them):
    output episode indices are shifted by the episodes kept in earlier shards."""
    episodes, offset = [], 0
    for rep in reports:
        for ep in rep["episodes"]:
            ep = dict(ep)
            if ep.get("output_episode_index") is not None:
                ep["output_episode_index"] += offset
            episodes.append(ep)
        offset += rep["summary"]["kept"]
    return {"shards": [r["shard"] for r in reports], "summary": summarize(episodes), "episodes": episodes}
