"""``lerobot-tag-experiment``: record -> pretrain -> train (seeds x counterfactual_prob) -> sensitivity -> attention
-> evaluate -> report.

Every step is a project or LeRobot CLI (``lerobot-tag-record``, ``lerobot-train``, ``lerobot-eval``);
each is skipped when its output exists and training resumes from its last checkpoint, so the
experiment can run across several sessions. Checkpoints and logs go to ``output_dir`` (not
committed); one small JSON per evaluation cell goes to ``results_dir`` (committed), from which
``docs_path`` and its plots are generated. The defaults keep everything under ``output_dir``, so a run
without ``--config_path`` never writes into a committed recipe's results or page (the recipes are
``experiments/*/config.yaml``). With ``base_checkpoint`` set, the ``pretrain`` stage writes a grounding-pretrained
base per policy type there (lerobot_tag/pretraining, docs/pretraining.md) and every run trains from it
(``lerobot-train --policy.path=<base>``); without it, the stage does nothing and runs train from scratch.

    lerobot-tag-experiment --stages='[train]' --seeds='[1]' --counterfactual_probs='[0.1]'
    lerobot-tag-experiment --stages='[eval,report]' --eval.suite_settings='[d6,camera]'
"""

import json
import logging
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path

from lerobot.configs import parser

from .. import registry
from ..cli_help import doc_summary, print_help_if_asked
from ..envs.inpainted_background import BACKGROUND_SOURCES
from ..envs.settings import parse_setting
from ..pretraining.config import PretrainSpec
from ..reporting import provenance
from ..reporting.layout import DEFAULT_POLICY_TYPE, TrainRun
from . import commands
from .grounding_curve import CURVE_FILE, measure_curve, training_checkpoints
from .plan import EvalPlan
from .verdicts import PrimaryClaim

STAGES = ("record", "pretrain", "train", "sensitivity", "attention", "eval", "report")
SENSITIVITY_EPISODES = 20
POLICY_TYPES = registry.names()
logger = logging.getLogger(__name__)


@dataclass
class TrainSpec:
    steps: int = 7000  # lerobot-train --steps; also the cosine schedule's decay steps (--policy.scheduler_decay_steps)
    batch_size: int = 32  # lerobot-train --batch_size
    save_freq: int = 1000  # lerobot-train --save_freq: a checkpoint every this many steps (the sensitivity curve's)
    chunk_size: int = 10  # --policy.chunk_size: actions per sampled chunk
    n_action_steps: int = 5  # --policy.n_action_steps: actions of each chunk executed before the next is sampled
    lr: float = 3e-4  # --policy.optimizer_lr: the peak learning rate
    warmup_steps: int = 200  # --policy.scheduler_warmup_steps
    num_workers: int = 1  # lerobot-train --num_workers: data loader processes


@dataclass
class ExperimentConfig:
    output_dir: str = "outputs/experiment"  # data, checkpoints, lerobot-eval outputs and logs (not committed)
    # One JSON per evaluation cell and per run's sensitivity, <results_dir>/<run>/<setting>/<cell>.json (the
    # committed results the pages are generated from).
    results_dir: str = "outputs/experiment/results"
    # The stages to run; they run in the order record, pretrain, train, sensitivity, attention, eval, report whatever
    # the list's.
    stages: list[str] = field(default_factory=lambda: list(STAGES))
    # Training data: scripted-expert demonstrations of this setting.
    train_setting: str = "nominal"
    image_size: int = 64  # camera image side, in pixels, for recording, training and evaluation
    num_episodes: int = 1000  # expert demonstrations recorded (lerobot-tag-record --num_episodes)
    noise_std: float = 0.3  # DART noise of the recorded episodes (lerobot-tag-record --noise_std)
    stream_storage: str = "sidecar"  # how the recorder stores the erased stream (sidecar | image | video)
    record_seed: int = 0  # the recorder's first episode seed (lerobot-tag-record --seed)
    seeds: list[int] = field(default_factory=lambda: [1, 2, 3])  # training seeds: one run per seed and prob
    # --policy.counterfactual_prob of each training arm (0: the plain baseline), one run per seed and prob.
    counterfactual_probs: list[float] = field(default_factory=lambda: [0.1, 0.0])
    # The TAG policy types trained (each at model_size tiny); runs other than tag_pi0's are named after theirs.
    policy_types: list[str] = field(default_factory=lambda: [DEFAULT_POLICY_TYPE])
    # Where the swap's erased frames and the evaluation's background come from: "render" (exact, the env's) or
    # an OpenCV backend ("telea", "ns"): the recorded target masks inpainted by lerobot-tag-synthesize
    # --masks=dataset for training, and the first frame inpainted (--env.background_source) for evaluation,
    # which is what a real robot can have. The demonstrations are the same as with "render".
    counterfactual_source: str = "render"
    # Other arms of this experiment (label -> its results_dir), compared with this one on its page, seed by seed
    # and scene by scene (experiment/arms.py).
    arms: dict[str, str] = field(default_factory=dict)
    # The same recipe trained on other policy types (policy type -> its results_dir), compared with this one on
    # its page (experiment/bases.py).
    bases: dict[str, str] = field(default_factory=dict)
    # The page's primary claims, fixed before their verdicts are computed (experiment/verdicts.py, the rule in
    # reporting/verdict.py); the page opens with their verdicts, and every other test on it is exploratory.
    primary_claims: list[PrimaryClaim] = field(default_factory=list)
    # A README whose what-holds block the report stage rewrites from this page's verdicts (the project's main page).
    readme: str = ""
    # Where each run's final checkpoint is kept once trained (``<checkpoints_dir>/<run>``, committed), and
    # where training and evaluation look first: output_dir does not outlive a session, and a run takes longer
    # to train than to evaluate. Empty: checkpoints stay in output_dir only.
    checkpoints_dir: str = ""
    # Where each run's action tokens look (lerobot-tag-attention): one folder per run under attention_dir
    # (committed), on the first attention_scenes evaluation scenes of each attention setting; the report stage
    # writes attention.md beside docs_path from every folder there. Empty: no attention stage.
    attention_dir: str = ""
    attention_settings: list[str] = field(default_factory=lambda: ["d6", "near"])  # the attention stage's settings
    attention_scenes: int = 100  # the attention stage's scenes per setting (from eval_seed)
    # A base checkpoint every run starts from (lerobot-train --policy.path=<it>, its tiny sizes from its config) instead
    # of random weights: the grounding-pretrained policy the pretrain stage writes there (docs/pretraining.md).
    # "{policy_type}" in it stands for each policy type (one base per type). Empty: every run trains from scratch.
    base_checkpoint: str = ""
    pretrain: PretrainSpec = field(default_factory=PretrainSpec)  # the pretrain stage's recipe (with base_checkpoint)
    train: TrainSpec = field(default_factory=TrainSpec)
    eval: EvalPlan = field(default_factory=EvalPlan)
    eval_episodes: int = 100  # episodes per evaluation cell (lerobot-eval --eval.n_episodes)
    eval_batch_size: int = 50  # envs stepped together in each lerobot-eval (--eval.batch_size)
    # Cells evaluated at once, each its own lerobot-eval process (one core each at OMP_NUM_THREADS=1). The bases
    # runs used 3 on 2 cores (30 cells in 23 min); 2 against 3 workers has not been timed.
    eval_workers: int = 1
    # Held out: recording uses seeds record_seed .. record_seed + ~1.5 * num_episodes.
    eval_seed: int = 100_000
    docs_path: str = "outputs/experiment/results.md"  # the results page the report stage writes
    images_dir: str = "outputs/experiment/images"  # the plots of the results page (and of the attention page)

    def __post_init__(self):
        bad = [s for s in self.stages if s not in STAGES]
        if bad:
            raise ValueError(f"Unknown stages {bad}; use some of {list(STAGES)}.")
        if self.eval_seed < self.record_seed + 2 * self.num_episodes:
            raise ValueError(
                f"eval_seed={self.eval_seed} overlaps the recording seeds (from {self.record_seed}); "
                f"use --eval_seed >= {self.record_seed + 2 * self.num_episodes} so evaluation is held out."
            )
        if self.eval_episodes < 1 or self.eval_batch_size < 1 or self.eval_workers < 1:
            raise ValueError("eval_episodes, eval_batch_size and eval_workers must be at least 1.")
        for p in self.counterfactual_probs:
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"counterfactual_prob {p} is not in [0, 1].")
        bad = [t for t in self.policy_types if t not in POLICY_TYPES]
        if bad or not self.policy_types:
            raise ValueError(f"policy_types={self.policy_types}: use a non-empty subset of {list(POLICY_TYPES)}.")
        bad = [t for t in self.bases if t not in POLICY_TYPES]
        if bad:
            raise ValueError(f"bases={list(self.bases)}: each key is a policy type, one of {list(POLICY_TYPES)}.")
        if self.counterfactual_source not in BACKGROUND_SOURCES:
            raise ValueError(
                f"counterfactual_source={self.counterfactual_source!r}: use one of "
                f"{list(BACKGROUND_SOURCES)} (render: exact; telea, ns: OpenCV inpainting)."
            )
        parse_setting(self.train_setting)
        for setting in self.attention_settings:
            parse_setting(setting)
        if self.attention_dir and self.counterfactual_source != "render":
            raise ValueError(
                f"attention_dir with counterfactual_source={self.counterfactual_source!r}: the attention "
                "tool guides with the exact background only; leave attention_dir empty for this arm."
            )
        if self.base_checkpoint:
            if len(set(self.policy_types)) > 1 and "{policy_type}" not in self.base_checkpoint:
                raise ValueError(
                    f"base_checkpoint={self.base_checkpoint!r} is one folder for {len(set(self.policy_types))} policy "
                    "types; write {policy_type} in it (e.g. checkpoints/grounded_bases/{policy_type})."
                )
            self.pretrain.check_disjoint(self.reserved_seeds)  # no pretraining scene is a recorded or evaluated one
        self.eval.cells(TrainRun(0.1, 0))  # validates settings and modes before anything runs

    @property
    def runs(self) -> list[TrainRun]:
        return [TrainRun(p, s, t) for t in self.policy_types for p in self.counterfactual_probs for s in self.seeds]

    @property
    def reserved_seeds(self) -> dict[str, range]:
        """The reset seeds recording and evaluation use (cells, attention and sensitivity all start at eval_seed)."""
        span = max(self.eval_episodes, self.attention_scenes, SENSITIVITY_EPISODES)
        return {
            "recording": range(self.record_seed, self.record_seed + 2 * self.num_episodes),
            "evaluation": range(self.eval_seed, self.eval_seed + span),
        }

    def base_for(self, policy_type: str) -> Path | None:
        """The base checkpoint ``policy_type``'s runs start from (None: from scratch)."""
        return Path(self.base_checkpoint.format(policy_type=policy_type)) if self.base_checkpoint else None

    @property
    def inpainted(self) -> bool:
        return self.counterfactual_source != "render"

    @property
    def recorded_root(self) -> Path:
        """The recorder's demonstrations (with the target masks too when the counterfactuals are inpainted)."""
        return Path(self.output_dir) / "data" / self.train_setting

    @property
    def dataset_root(self) -> Path:
        """What training reads: the recording, or its copy whose frame store holds the inpainted frames."""
        if self.inpainted:
            return self.recorded_root.with_name(f"{self.train_setting}_{self.counterfactual_source}")
        return self.recorded_root

    @property
    def repo_id(self) -> str:
        return f"local/tag_clutter_{self.train_setting.replace('+', '_')}"

    def train_dir(self, run: TrainRun) -> Path:
        return Path(self.output_dir) / "train" / run.name

    def kept_checkpoint(self, run: TrainRun) -> Path | None:
        """Where the run's final checkpoint is kept (None: it is not)."""
        return Path(self.checkpoints_dir) / run.name if self.checkpoints_dir else None

    def checkpoint(self, run: TrainRun) -> Path:
        """The run's final ``pretrained_model``: the kept copy when there is one, else output_dir's."""
        kept = self.kept_checkpoint(run)
        if commands.has_weights(kept):
            return kept
        return commands.final_checkpoint(self.train_dir(run), self.train.steps)

    def train_args(self, run: TrainRun) -> list[str]:
        t = self.train
        base = self.base_for(run.policy_type)
        # From a base, its config.json gives the type and the tiny sizes; the flags below override the rest.
        policy = [f"--policy.path={base}"] if base else [f"--policy.type={run.policy_type}", "--policy.model_size=tiny"]
        return [
            *policy,
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            f"--policy.chunk_size={t.chunk_size}",
            f"--policy.n_action_steps={t.n_action_steps}",
            f"--policy.optimizer_lr={t.lr}",
            f"--policy.scheduler_warmup_steps={t.warmup_steps}",
            f"--policy.scheduler_decay_steps={t.steps}",
            f"--policy.counterfactual_prob={run.counterfactual_prob}",
            f"--dataset.repo_id={self.repo_id}",
            f"--dataset.root={self.dataset_root}",
            f"--batch_size={t.batch_size}",
            f"--save_freq={t.save_freq}",
            "--log_freq=100",
            f"--num_workers={t.num_workers}",
            f"--seed={run.seed}",
            "--wandb.enable=false",
        ]


def result_path(cfg: ExperimentConfig, run: TrainRun, setting: str, cell: str) -> Path:
    return Path(cfg.results_dir) / run.name / setting / f"{cell}.json"


def sensitivity_path(cfg: ExperimentConfig, run: TrainRun) -> Path:
    return Path(cfg.results_dir) / run.name / "sensitivity.json"


def _evaluated_from(path: Path, sha: str) -> bool:
    """Whether the cell (or sensitivity) JSON at ``path`` exists and came from the checkpoint with this sha256."""
    return path.is_file() and provenance.checkpoint_sha(json.loads(path.read_text())) == sha


def run_sensitivity_stage(cfg: ExperimentConfig) -> None:
    """Whether each trained run reads its instruction (experiment/sensitivity.py), one JSON per run next to its
    cells, so that the page reports a run that does not ground as such instead of hiding it in a pool. A run
    whose checkpoint changed since it was measured is measured again."""
    from .sensitivity import measure

    environment = cache(provenance.environment)  # the software and machine part, measured once for the stage
    for run in cfg.runs:
        ckpt, path = cfg.checkpoint(run), sensitivity_path(cfg, run)
        if not commands.has_weights(ckpt):
            logger.warning("skipping the sensitivity of %s: no final checkpoint at %s yet", run.name, ckpt)
            continue
        source = provenance.checkpoint(ckpt, Path(cfg.output_dir))
        if _evaluated_from(path, source["checkpoint"]["sha256"]):
            continue
        result = measure(
            str(ckpt),
            image_size=cfg.image_size,
            episodes=SENSITIVITY_EPISODES,
            seed=cfg.eval_seed,
            background_source=cfg.counterfactual_source,
        )
        commands.write_json_atomic(
            path,
            {
                "run": run.name,
                "policy_type": run.policy_type,
                "counterfactual_prob": run.counterfactual_prob,
                "train_seed": run.seed,
                "counterfactual_source": cfg.counterfactual_source,
                **result,
                "provenance": {"status": "recorded", **source, **environment()},
            },
        )
        logger.info(
            "%s %s its instruction (change %.2f of the chunk norm)",
            run.name,
            "reads" if result["grounds"] else "does NOT read",
            result["instruction_change"] / result["chunk_norm"],
        )
    for run in cfg.runs:
        run_sensitivity_curve(cfg, run, measure, environment)


def run_sensitivity_curve(cfg: ExperimentConfig, run: TrainRun, measure, environment) -> None:
    """The run's sensitivity at each checkpoint its training kept under ``output_dir`` (experiment/
    grounding_curve.py); nothing to do once that folder is gone. ``environment()`` gives the software and machine
    part of provenance."""
    checkpoints = training_checkpoints(cfg.train_dir(run))
    if not checkpoints:
        return
    header = {
        "run": run.name,
        "policy_type": run.policy_type,
        "counterfactual_prob": run.counterfactual_prob,
        "train_seed": run.seed,
        "counterfactual_source": cfg.counterfactual_source,
        "episodes": SENSITIVITY_EPISODES,
        "first_episode_seed": cfg.eval_seed,
    }
    final = sensitivity_path(cfg, run)  # the same episodes: its checkpoint's point is not measured again
    # guidance scales are not needed for the ratio: w = 1 only, with the black uncond (no extra rendering)
    measure_curve(
        Path(cfg.results_dir) / run.name / CURVE_FILE,
        header,
        checkpoints,
        lambda ckpt: measure(
            str(ckpt),
            image_size=cfg.image_size,
            episodes=SENSITIVITY_EPISODES,
            seed=cfg.eval_seed,
            scales=(),
            modes=("black",),
            background_source=cfg.counterfactual_source,
        ),
        Path(cfg.output_dir),
        environment,
        json.loads(final.read_text()) if final.is_file() else None,
    )


def evaluate_cell(cfg: ExperimentConfig, run: TrainRun, ckpt: Path, setting, cell, env: dict) -> None:
    """One cell: ``lerobot-eval`` on held-out seeds, then its JSON, written atomically (a cell that fails or is
    interrupted leaves no JSON, so a rerun evaluates it again)."""
    out = Path(cfg.output_dir)
    source = provenance.collect(ckpt, out, env)  # hashed before the evaluation reads it
    eval_dir = out / "eval" / run.name / setting.name / cell.name
    t0 = time.time()
    streams = cell.env_stream_args()
    if cfg.inpainted and cell.reads_background:
        streams.append(f"--env.background_source={cfg.counterfactual_source}")
    info, episodes = commands.evaluate(
        ckpt,
        eval_dir,
        setting.env_args(cfg.image_size) + streams,
        cell.policy_args(),
        cfg.eval_episodes,
        cfg.eval_batch_size,
        cfg.eval_seed,
        out / "logs" / "eval" / run.name / f"{setting.name}_{cell.name}.log",
    )
    commands.write_json_atomic(
        result_path(cfg, run, setting.name, cell.name),
        {
            "run": run.name,
            "policy_type": run.policy_type,
            "counterfactual_prob": run.counterfactual_prob,
            "train_seed": run.seed,
            "counterfactual_source": cfg.counterfactual_source,
            "train_steps": cfg.train.steps,
            "setting": asdict(setting),
            "guidance_scale": cell.guidance_scale,
            "uncond_mode": cell.uncond_mode if cell.guidance_scale != 1 else None,
            "guidance_interval": cell.interval_bounds,
            "interval": cell.interval if cell.guidance_scale != 1 else "all",
            "schedule_sweep": cell.schedule,
            **(
                {"guider": cell.guider, "guider_args": list(cell.guider_args), "guider_sweep": True}
                if cell.guider
                else {}
            ),
            "eval_seed": cfg.eval_seed,
            "n_episodes": len(episodes),
            "lerobot_eval": {k: info["overall"][k] for k in ("pc_success", "avg_sum_reward", "n_episodes")},
            "eval_s": round(time.time() - t0, 1),
            "machine": platform.machine(),
            "provenance": source,
            "episodes": [
                {
                    k: e[k]
                    for k in (
                        "episode_seed",
                        "instruction",
                        "steps",
                        "is_success",
                        "wrong_object",
                        "near_miss",
                        "process_score",
                    )
                }
                for e in episodes
            ],
        },
    )


def run_pretrain_stage(cfg: ExperimentConfig) -> None:
    """The grounding-pretrained base of each policy type at its ``base_checkpoint`` (lerobot_tag/pretraining): a
    finished base of this recipe is kept, an interrupted pretraining resumes from its checkpoint under
    ``<output_dir>/pretrain/<type>``; the scenes are rendered once for every type (``<output_dir>/pretrain/scenes``)."""
    from ..pretraining import pretrain

    out = Path(cfg.output_dir) / "pretrain"
    for policy_type in dict.fromkeys(cfg.policy_types):
        pretrain(
            policy_type,
            cfg.pretrain,
            cfg.base_for(policy_type),
            out / policy_type,
            out / "scenes",
            cfg.image_size,
            reserved=cfg.reserved_seeds,
        )


def base_record(cfg: ExperimentConfig, run: TrainRun) -> dict | None:
    """What the run's training records of the base it starts from (path, sha256, recipe), or None without one."""
    from ..pretraining import finished_record

    base = cfg.base_for(run.policy_type)
    if base is None:
        return None
    record = finished_record(base)
    if record is None:
        raise SystemExit(
            f"{run.name} starts from base_checkpoint {base}, which holds no finished base yet: run the pretrain "
            "stage first (--stages='[pretrain,train]')."
        )
    return {
        "path": base.as_posix(),
        "sha256": record["model_sha256"],
        "policy_type": record["policy_type"],
        "fingerprint": record["fingerprint"],
        "pretraining_steps": record["steps"],
        "held_out": record["held_out"],
    }


def run_attention_stage(cfg: ExperimentConfig) -> None:
    """``lerobot-tag-attention`` on each run with a checkpoint, into ``<attention_dir>/<run>`` (resumable). A
    folder that measured another checkpoint (the run was retrained) is measured again from scratch."""
    import shutil

    from ..attention.capture import has_layout
    from ..attention.cli import AttentionConfig, run_attention

    for run in cfg.runs:
        ckpt, out = cfg.checkpoint(run), Path(cfg.attention_dir) / run.name
        if not commands.has_weights(ckpt):
            logger.warning("skipping the attention of %s: no final checkpoint at %s yet", run.name, ckpt)
            continue
        if not has_layout(registry.get(run.policy_type).policy_cls):
            logger.warning(
                "skipping the attention of %s: %s has no attention capture (docs/attention.md)",
                run.name,
                run.policy_type,
            )
            continue
        recorded = out / "run.json"
        sha = provenance.sha256_file(ckpt / "model.safetensors")
        if recorded.is_file() and json.loads(recorded.read_text()).get("policy_sha256") != sha:
            logger.warning("%s: %s measured another checkpoint; measuring %s again", run.name, out, ckpt)
            shutil.rmtree(out)
        run_attention(
            AttentionConfig(
                policy_path=str(ckpt),
                settings=list(cfg.attention_settings),
                first_seed=cfg.eval_seed,
                num_scenes=cfg.attention_scenes,
                image_size=cfg.image_size,
                experiment_run=run.name,
                output_dir=str(out),
                torch_threads=1,
            )
        )


def run_eval_stage(cfg: ExperimentConfig) -> None:
    """Every cell without a result JSON from the run's current checkpoint, ``eval_workers`` at a time: a cell
    from another checkpoint, or from one it did not record (a retrained run's), is evaluated again, so that
    one run's cells never mix checkpoints. When a cell fails, the cells not yet started are dropped, those
    running finish and keep their JSON, and the first failure is raised."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
    from itertools import islice

    from tqdm import tqdm

    todo = []
    for run in cfg.runs:
        ckpt = cfg.checkpoint(run)
        if not commands.has_weights(ckpt):
            logger.warning("skipping evaluation of %s: no final checkpoint at %s yet", run.name, ckpt)
            continue
        sha = provenance.sha256_file(ckpt / "model.safetensors")
        missing = [(s, c, result_path(cfg, run, s.name, c.name)) for s, c in cfg.eval.cells(run)]
        missing = [(s, c, p) for s, c, p in missing if not _evaluated_from(p, sha)]
        stale = sum(p.is_file() for *_, p in missing)
        if stale:
            logger.warning(
                "%s: %d cells come from another checkpoint than %s (sha256 %s...) and are evaluated again",
                run.name,
                stale,
                ckpt,
                sha[:12],
            )
        todo += [(run, ckpt, s, c) for s, c, _ in missing]
    if not todo:
        return
    env = provenance.environment()  # the same for every cell of this stage
    # Threads only wait: each cell's work is its own lerobot-eval process. A cell is submitted only when one
    # has finished cleanly, so no cell starts after a failure.
    queue = iter(todo)
    with (
        ThreadPoolExecutor(max_workers=cfg.eval_workers) as pool,
        tqdm(total=len(todo), desc="eval cells", unit="cell") as bar,
    ):
        running = {pool.submit(evaluate_cell, cfg, *item, env) for item in islice(queue, cfg.eval_workers)}
        while running:
            done, running = wait(running, return_when=FIRST_COMPLETED)
            bar.update(len(done))
            failed = [f.exception() for f in done if f.exception() is not None]
            if failed:
                wait(running)  # those already running finish and keep their JSON
                raise failed[0]
            running |= {pool.submit(evaluate_cell, cfg, *item, env) for item in islice(queue, len(done))}


@parser.wrap()
def experiment(cfg: ExperimentConfig) -> None:
    out = Path(cfg.output_dir)
    if "record" in cfg.stages:
        setting = parse_setting(cfg.train_setting)
        commands.record(
            cfg.recorded_root,
            cfg.repo_id,
            setting.env_args(cfg.image_size)[1:],
            cfg.num_episodes,
            cfg.noise_std,
            cfg.record_seed,
            out / "logs" / f"record_{cfg.train_setting}.log",
            cfg.stream_storage,
            target_mask=cfg.inpainted,
        )
        if cfg.inpainted:
            commands.inpaint(
                cfg.recorded_root,
                cfg.repo_id,
                cfg.dataset_root,
                cfg.counterfactual_source,
                out / "logs" / f"inpaint_{cfg.train_setting}.log",
            )
    if "pretrain" in cfg.stages and cfg.base_checkpoint:
        run_pretrain_stage(cfg)
    if "train" in cfg.stages:
        for run in cfg.runs:
            kept = cfg.kept_checkpoint(run)
            if commands.has_weights(kept):
                logger.info("%s: trained already, kept at %s", run.name, kept)
                continue
            base = base_record(cfg, run)
            commands.check_base(cfg.train_dir(run), base)
            done = commands.train(
                cfg.train_dir(run), cfg.train.steps, cfg.train_args(run), out / "logs" / f"train_{run.name}.log"
            )
            if base is not None:  # kept with the checkpoint: its cells' and sensitivity's provenance name the base
                commands.write_json_atomic(done / provenance.BASE_RECORD, base)
            if kept is not None:
                commands.archive(done, kept)
    if "sensitivity" in cfg.stages:
        run_sensitivity_stage(cfg)
    if "attention" in cfg.stages and cfg.attention_dir:
        run_attention_stage(cfg)
    if "eval" in cfg.stages:
        run_eval_stage(cfg)
    if "report" in cfg.stages:
        from ..attention.runs import run_folders
        from .report import ATTENTION_PAGE, write_report

        write_report(Path(cfg.results_dir), Path(cfg.docs_path), Path(cfg.images_dir))
        folders = run_folders(Path(cfg.attention_dir)) if cfg.attention_dir else []
        if folders:
            from ..attention.report import report_command
            from ..attention.report import write_report as write_attention_report

            page = Path(cfg.docs_path).parent / ATTENTION_PAGE
            # the page names the command that writes it where this stage does (--docs for the committed recipe's)
            command = report_command(folders, page, Path(cfg.images_dir), Path(cfg.results_dir))
            write_attention_report(folders, page, Path(cfg.images_dir), Path(cfg.results_dir), command)


USAGE = "%(prog)s [--config_path=experiments/<recipe>/config.yaml] [--stages='[train]'] [--option=value ...]"


def main() -> None:
    if print_help_if_asked(
        ExperimentConfig,
        "lerobot-tag-experiment",
        sys.argv[1:],
        USAGE,
        doc_summary(__doc__),
        'Full guide: README.md, "The experiment", and experiments/*/config.yaml.',
    ):
        return
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    experiment()


if __name__ == "__main__":
    main()
