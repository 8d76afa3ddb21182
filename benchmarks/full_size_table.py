"""docs/policy.md's full-size tables, rendered from the JSON files of ``benchmarks/full_size.py``.

    python benchmarks/full_size_table.py                    # print the tables
    python benchmarks/full_size_table.py --write docs/policy.md   # replace them between the markers

The docs hold exactly what :func:`render` makes of ``benchmarks/results/full_size/*.json``
(tests/policy/test_full_size_table.py checks it), so a number there always has its JSON beside it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "full_size"
BEGIN, END = "<!-- full_size_table:begin -->", "<!-- full_size_table:end -->"
TYPES = ("tag_pi0", "tag_pi05", "tag_smolvla")
DTYPES = ("float32", "bfloat16")
GUIDED = ("TAG background, cached", "TAG black, cached", "TAG erase (per-frame embed)", "naive two-pass TAG")


def load(results: Path = RESULTS) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(results.glob("*.json"))]


def _order(run: dict) -> tuple:
    t = run["policy_type"]
    return (
        TYPES.index(t) if t in TYPES else len(TYPES),
        t,
        DTYPES.index(run["dtype"]) if run["dtype"] in DTYPES else 9,
    )


def _load(machine: dict) -> str:
    before = machine["load_avg_before"][0]
    return f"{before:.2f}" + (" (busy)" if machine["busy"] else "")


def timing_table(runs: list[dict]) -> list[str]:
    rows = [r for r in runs if r["mode"] == "time" and r["model_size"] == "full" and r["device"] == "cpu"]
    if not rows:
        return ["(no full-size CPU timing has been recorded yet)"]
    head = (
        "| type | dtype | params | build s | peak RSS GB | plain s | TAG background, cached | TAG black, cached | "
        "TAG erase | naive two-pass | steps, rounds | load before |"
    )
    lines = [head, "|" + "---|" * 12]
    for r in sorted(rows, key=_order):
        run = next(x for x in r["runs"] if x["batch_size"] == 1)
        res = run["results"]
        cells = [
            f"{res[c]['ratio_vs_plain']:.2f}x, cpu {res[c]['cpu_ratio_vs_plain']:.2f}x (floor {res[c]['floor']:.2f})"
            for c in GUIDED
        ]
        lines.append(
            f"| {r['policy_type']} | {r['dtype']} | {r['params_M']:.0f}M | {r['build_s']:.0f} | "
            f"{r['memory_end']['peak_rss_gb']:.1f} | {res['plain (w = 1)']['median_s']:.2f} | "
            + " | ".join(cells)
            + f" | {r['num_steps']}, {r['rounds']} | {_load(r['machine'])} |"
        )
    return lines


def flops_table(runs: list[dict]) -> list[str]:
    rows = [r for r in runs if r["mode"] == "time" and r["model_size"] == "full" and r["device"] == "cpu"]
    seen, lines = set(), []
    for r in sorted(rows, key=_order):
        if r["policy_type"] in seen:
            continue  # FLOPs do not depend on the dtype
        seen.add(r["policy_type"])
        f = next(x for x in r["runs"] if x["batch_size"] == 1)["flops"]
        share = (f["prefix"] + f["steps"] * f["expert_step"]) / f["chunk"]["plain"]
        lines.append(
            f"| {r['policy_type']} | {f['image_embed'] / 1e9:.0f} | {f['cameras']} | {f['prefix'] / 1e9:.0f} | "
            f"{f['expert_step'] / 1e9:.1f} | {f['steps']} | {f['chunk']['plain'] / 1e12:.2f} | {share:.2f} |"
        )
    if not lines:
        return []
    head = (
        "| type | E: one camera, GFLOP | C | P: prefix at B = 1, GFLOP | D: expert step, GFLOP | N | plain chunk, "
        "TFLOP | (P + N D) / plain |"
    )
    return [head, "|" + "---|" * 8, *lines]


def check_table(runs: list[dict]) -> list[str]:
    rows = [r for r in runs if r["mode"] == "check" and r["model_size"] == "full"]
    if not rows:
        return []
    lines = [
        "| type | dtype | steps | w = 1 equals LeRobot's chunk | guided vs two-pass: max abs diff (max abs value) |",
        "|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=_order):
        c = r["check"]
        lines.append(
            f"| {r['policy_type']} | {r['dtype']} | {r['num_steps']} | {'yes' if c['w1_equal'] else 'NO'} "
            f"(torch.equal) | {c['guided_max_abs_diff']:.1e} ({c['guided_max_abs_value']:.2f}) |"
        )
    return lines


def first_step_table(runs: list[dict]) -> list[str]:
    rows = [r for r in runs if r["mode"] == "first_step"]
    if not rows:
        return []
    lines = [
        "| base -> type | dtype | LeRobot build s | save s | convert s | strict load s | chunk w = 1 equals "
        "LeRobot's | checkpoint GB | peak RSS GB | load before |",
        "|" + "---|" * 10,
    ]
    for r in sorted(rows, key=_order):
        fs, t = r["first_step"], r["first_step"]["timings"]
        ok = fs["result"]["chunk_equal_w1"] and fs["result"]["actions_equal_w1"]
        base = r["policy_type"].removeprefix("tag_")
        lines.append(
            f"| {base} -> {r['policy_type']} | {r['dtype']} | {t['lerobot_build_s']:.0f} | {t['lerobot_save_s']:.0f} | "
            f"{t['convert_s']:.0f} | {t['tag_load_s']:.0f} | {'yes' if ok else 'NO'} | "
            f"{fs['result']['checkpoint_gb']:.1f} | {r['memory_end']['peak_rss_gb']:.1f} | {_load(r['machine'])} |"
        )
    return lines


def render(results: Path = RESULTS) -> str:
    """The generated block (between the markers, without them)."""
    runs = load(results)
    parts = [timing_table(runs), flops_table(runs), check_table(runs), first_step_table(runs)]
    return "\n\n".join("\n".join(p) for p in parts if p)


def replace(doc: str, block: str) -> str:
    """``doc`` with the text between the markers replaced by ``block``."""
    if BEGIN not in doc or END not in doc:
        raise ValueError(f"the document has no {BEGIN} ... {END} markers")
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{block}\n{END}{tail}"


def generated(doc: str) -> str:
    """The block between the markers of ``doc``."""
    return doc.split(BEGIN, 1)[1].split(END, 1)[0].strip("\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", type=Path, default=RESULTS)
    parser.add_argument("--write", type=Path, default=None, help="a document with the markers, rewritten in place")
    args = parser.parse_args()
    block = render(args.results)
    if args.write is None:
        print(block)
        return
    args.write.write_text(replace(args.write.read_text(), block))
    print(f"wrote the tables into {args.write}")


if __name__ == "__main__":
    main()
