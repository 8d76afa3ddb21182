"""What a vector env of tag_clutter scenes pays to start rendering: one render context per scene (a
``mujoco.Renderer`` each, as tag_clutter did) against one per process and layout (``envs/rendering.py``).

    MUJOCO_GL=egl python benchmarks/render_contexts.py [--scenes 1 10 50] [--rounds 4]

Each case builds ``n`` scenes of the experiment's ``d6`` layout (7 blocks, 64 px) and renders each scene's front
camera once: lerobot-eval's first reset with ``--eval.batch_size=n``. The two cases alternate in rounds (ABAB), the
shared contexts are freed before each of its rounds so their one-time creation is counted, and the table gives the
median wall time per case and the ratio. Prints a table and a JSON line (appended to
``benchmarks/results/render_contexts.jsonl`` with ``--save``) with the load average, CPU, versions and commit; a
load of 0.5 or more is warned about, since a busy core compresses ratios.
"""

import argparse
import json
import os
import platform
import statistics
import time
from importlib.metadata import version
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from lerobot_tag.envs import rendering
from lerobot_tag.envs.scene import build_model
from lerobot_tag.reporting.provenance import cpu_model, git_state

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "render_contexts.jsonl"
LAYOUT, SIZE = (7, False), 64  # d6: the target and 6 distractors, reach (no zone)
BUSY_LOAD = 0.5


def own_contexts(models) -> list[np.ndarray]:
    out = []
    for model, data in models:
        r = mujoco.Renderer(model, SIZE, SIZE)
        r.update_scene(data, camera="front")
        out.append(r.render().copy())
        r.close()  # tag_clutter kept each until the env closed; closing here only lowers memory
    return out


def shared_contexts(models) -> list[np.ndarray]:
    return [rendering.SharedContextRenderer(model, LAYOUT, SIZE).render(data, "front") for model, data in models]


def time_case(case, n: int) -> float:
    models = []
    for _ in range(n):
        model, _ = build_model(*LAYOUT)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        models.append((model, data))
    if case is shared_contexts:
        rendering.free_shared_contexts()
    t = time.perf_counter()
    case(models)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, nargs="+", default=[1, 10, 50])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--save", action="store_true", help=f"append the JSON line to {RESULTS.relative_to(REPO)}")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    if load >= BUSY_LOAD:
        print(f"warning: load average {load:.2f} >= {BUSY_LOAD}: the machine is busy; ratios come out compressed.")
    a, b = own_contexts, shared_contexts
    models = [build_model(*LAYOUT)[0]]
    data = mujoco.MjData(models[0])
    mujoco.mj_forward(models[0], data)
    np.testing.assert_array_equal(a([(models[0], data)])[0], b([(models[0], data)])[0])  # the same pixels
    rows = []
    for n in args.scenes:
        times = {a.__name__: [], b.__name__: []}
        for _ in range(args.rounds):
            for case in (a, b):
                times[case.__name__].append(time_case(case, n))
        own, shared = statistics.median(times[a.__name__]), statistics.median(times[b.__name__])
        rows.append(
            {
                "scenes": n,
                "own_s": round(own, 3),
                "shared_s": round(shared, 3),
                "ratio": round(own / shared, 2),
                "rounds": args.rounds,
            }
        )
    print(f"\n{'scenes':>6} | {'own context s':>13} | {'shared s':>8} | {'own / shared':>12}")
    for r in rows:
        print(f"{r['scenes']:>6} | {r['own_s']:>13.3f} | {r['shared_s']:>8.3f} | {r['ratio']:>11.2f}x")
    out = {
        "benchmark": "render_contexts",
        "layout": {"blocks": LAYOUT[0], "zone": LAYOUT[1], "image_size": SIZE},
        "rows": rows,
        "machine": {
            "load_avg_1min": load,
            "load_avg_1min_after": os.getloadavg()[0],
            "cpu": cpu_model(),
            "platform": platform.platform(),
            "mujoco_gl": os.environ.get("MUJOCO_GL"),
        },
        "versions": {"mujoco": version("mujoco"), "lerobot_policy_tag": version("lerobot_policy_tag")},
        "git": git_state(REPO),
    }
    print(json.dumps(out))
    if args.save:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        with open(RESULTS, "a") as f:
            f.write(json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
