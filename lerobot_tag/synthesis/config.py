"""Configuration of ``lerobot-tag-synthesize`` (draccus dataclasses, LeRobot style)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import draccus

from .detect import INITIAL_THRESHOLD, MAX_AREA_FRACTION, THRESHOLD_STEP

MODES = ("erase", "gray_mask", "black_mask")
STREAMS = ("erased", "background")
STREAM_STORAGES = ("feature", "sidecar")
MASK_SOURCES = ("detect", "dataset")


@dataclass
class DatasetSpec:
    repo_id: str = ""  # required; any name works for a local --dataset.root
    # Local dataset directory. Without it the dataset is fetched from the hub into HF_LEROBOT_HOME.
    root: str | None = None
    # Source episode indices to process (default: all). Sharding applies on top of this list.
    episodes: list[int] | None = None


@dataclass
class OutputSpec:
    root: str = ""  # required: the directory of the new dataset (must not exist yet)
    repo_id: str | None = None  # default: "<dataset.repo_id>_tag"
    # Per-episode results and reports live here until the output is assembled; default "<root>.work".
    work_dir: str | None = None
    push_to_hub: bool = False  # push the finished dataset under --output.repo_id
    private: bool = False  # with --output.push_to_hub: a private hub repository
    # "feature": the streams are LeRobot features (the camera's dtype; masks as images), as merging
    # shards needs. "sidecar": they go to the dataset's counterfactual frame store, which training
    # reads only for the swapped samples (what lerobot-tag-sidecar makes of a merged dataset).
    stream_storage: str = "feature"
    # With stream_storage=sidecar: copy the source's data, videos and metadata byte for byte and write only the
    # frame store, instead of re-encoding every camera (a second-generation encode changes the training frames,
    # a confound when the output is compared with the source). Needs all of the source's episodes, all kept.
    copy_source: bool = False


@dataclass
class ModelsConfig:
    """Hub ids (public defaults, for a machine with internet and a GPU) or local directories."""

    vlm: str = "Qwen/Qwen3-VL-8B-Instruct"  # target parsing, object listing, verification
    detector: str = "IDEA-Research/grounding-dino-base"  # boxes for the target / the movable objects
    tracker: str = "facebook/sam2.1-hiera-large"  # SAM 2 video masks from those boxes


@dataclass
class DetectionConfig:
    initial_threshold: float = INITIAL_THRESHOLD  # box threshold of the first attempt
    threshold_step: float = THRESHOLD_STEP  # added to the box threshold at each retry
    text_threshold: float = 0.25  # Grounding DINO's phrase threshold
    # An attempt whose boxes cover more of the frame than this is rejected and retried (the paper's rule).
    max_area_fraction: float = MAX_AREA_FRACTION
    # The background variant boxes every movable object and the robot arm; the paper applies the same
    # rule (0.15 of the frame), which a large arm in a close-up camera may exceed. Raise this for such cameras.
    background_max_area_fraction: float = MAX_AREA_FRACTION
    # Frame whose boxes prompt the tracker (tracked forward and, when > 0, backward). -1: detect on
    # ``prompt_candidates`` evenly spread frames and prompt on the one with the most confident box
    # (for targets hidden or out of view at the start).
    prompt_frame: int = 0
    prompt_candidates: int = 4  # with --detection.prompt_frame=-1: frames to detect on
    # Track at most this many boxes, the highest-scoring ones (0: all of them, as in the paper).
    # Tracking cost grows with the number of objects; area rejection still uses every box.
    max_boxes: int = 0


@dataclass
class ParseConfig:
    num_frames: int = 4  # frames sampled from the second half of the episode
    cache_path: str | None = None  # JSON instruction cache; default "<work_dir>/instruction_cache.json"
    max_objects: int = 10  # background variant: at most this many listed objects
    max_new_tokens: int = 64  # the VLM's answer length for parsing and listing


@dataclass
class InpaintConfig:
    backend: str = "telea"  # telea | ns | minimax_remover (optional external install) | registered names
    radius: int = 3  # OpenCV inpainting radius in pixels
    minimax_weights: str = ""  # minimax_remover: directory with its vae/, transformer/, scheduler/


@dataclass
class VerifyConfig:
    enabled: bool = True  # false: accept every attempt (recorded as unverified); no VLM needed for it
    num_frames: int = 4  # inpainted frames the VLM checks, spread over the episode


@dataclass
class ExecutorConfig(draccus.ChoiceRegistry):
    """How the shards run as a datatrove pipeline (``--executor.type=local|slurm``), as LeRobot ports and
    merges large datasets: one datatrove task per shard (rank = ``--shard_index``, world size =
    ``--num_shards``), then one merge task. Unset (the default): one shard, in this process."""

    # datatrove's logging dir (completion markers, per-task logs, stats); default "<work_dir>/datatrove".
    logs_dir: str | None = None

    @property
    def type(self) -> str:
        return self.get_choice_name(self.__class__)


@ExecutorConfig.register_subclass("local")
@dataclass
class LocalExecutorConfig(ExecutorConfig):
    # Shards synthesized at the same time, each in its own process with its own models (on one GPU they
    # share its memory). 1 runs them one after another in this process.
    workers: int = 1


@ExecutorConfig.register_subclass("slurm")
@dataclass
class SlurmExecutorConfig(ExecutorConfig):
    partition: str = ""  # required; `sinfo --format="%R"` lists them
    time: str = "24:00:00"  # per shard job
    cpus_per_task: int = 8  # --cpus-per-task of every job (shard or merge); each shard's torch threads too
    mem_per_cpu_gb: int = 4  # memory per CPU of every job, in GB
    gpus_per_task: int = 1  # the merge job asks for none
    workers: int = -1  # shard jobs running at once (the array's %N limit); -1: as many as Slurm allows
    job_name: str = "lerobot_tag_synthesize"  # the shard jobs' name; the merge job's gets "_merge" appended
    qos: str = ""  # empty: the cluster's default
    # Shell line that makes lerobot-tag-synthesize importable on the nodes; default: activate the virtual
    # environment running this command, if any.
    env_command: str = ""
    sbatch_args: dict[str, str] = field(default_factory=dict)  # more #SBATCH lines, e.g. {"account": "x"}
    # Write the sbatch scripts (and what they load) to the logs dir and print them; submit nothing.
    dry_run: bool = False


@dataclass
class SynthesizeConfig:
    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    output: OutputSpec = field(default_factory=OutputSpec)
    models: ModelsConfig = field(default_factory=ModelsConfig)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    parse: ParseConfig = field(default_factory=ParseConfig)
    inpaint: InpaintConfig = field(default_factory=InpaintConfig)
    verify: VerifyConfig = field(default_factory=VerifyConfig)
    # Comma-separated camera names or keys ("front" or "front,side"); default: every non-wrist camera.
    cameras: str = ""
    # erase: inpaint the target; gray_mask / black_mask: fill the target mask (the paper's ablations).
    mode: str = "erase"
    streams: str = "erased,background"  # comma-separated subset of erased,background
    # Where the erased stream's target masks come from. detect: parse the instruction, detect and track the
    # target (the models). dataset: the source's <cam>_target_mask stream (a feature or the frame store), for
    # simulated data or your own masks; dilated, inpainted and verified as usual, one attempt per episode.
    masks: str = "detect"
    max_attempts: int = 3  # detection thresholds tried per stream before the episode is dropped
    dilation_kernel: int = 5  # square kernel dilating every mask (tracked or from the dataset); 1: none
    num_shards: int = 1  # split the episodes into this many contiguous shards
    shard_index: int = 0  # the shard this run processes (by hand; an executor runs them all)
    device: str = "auto"  # auto: CUDA when available, else cpu
    # local | slurm: run every shard as a datatrove pipeline and merge them. Unset: this one shard, here.
    executor: ExecutorConfig | None = None

    def __post_init__(self):
        problems = []
        if not self.dataset.repo_id:
            problems.append("--dataset.repo_id is required (any name works for a local --dataset.root).")
        if not self.output.root:
            problems.append("--output.root is required: the directory of the new dataset (must not exist yet).")
        if self.mode not in MODES:
            problems.append(f"--mode={self.mode!r}: choose one of {list(MODES)}.")
        if self.masks not in MASK_SOURCES:
            problems.append(f"--masks={self.masks!r}: choose one of {list(MASK_SOURCES)}.")
        elif self.masks == "dataset" and "erased" not in self.stream_list:
            problems.append(
                "--masks=dataset gives the target masks of the erased stream; add erased to --streams "
                "(the background stream's masks always come from the models)."
            )
        bad = [s for s in self.stream_list if s not in STREAMS]
        if bad or not self.stream_list:
            problems.append(f"--streams={self.streams!r}: a comma-separated subset of {list(STREAMS)}.")
        if self.output.stream_storage not in STREAM_STORAGES:
            problems.append(
                f"--output.stream_storage={self.output.stream_storage!r}: choose one of {list(STREAM_STORAGES)}."
            )
        elif self.output.stream_storage == "sidecar" and self.num_shards > 1 and self.executor is None:
            problems.append(
                "--output.stream_storage=sidecar cannot be merged across shards (the store is keyed by the final "
                "frame indices): keep the default 'feature', merge the shards, then run lerobot-tag-sidecar; or "
                "run the shards with --executor.type=local|slurm, whose merge step renumbers the store."
            )
        if self.output.copy_source and (
            self.output.stream_storage != "sidecar" or self.dataset.episodes is not None or self.num_shards > 1
        ):
            problems.append(
                "--output.copy_source=true keeps the source's files as they are and adds the frame store: it needs "
                "--output.stream_storage=sidecar, every episode (no --dataset.episodes) and one shard."
            )
        if self.num_shards < 1 or not 0 <= self.shard_index < self.num_shards:
            problems.append(f"--shard_index must lie in [0, --num_shards) (got {self.shard_index}/{self.num_shards}).")
        if self.detection.prompt_frame < -1 or self.detection.prompt_candidates < 1:
            problems.append(
                "--detection.prompt_frame must be >= 0, or -1 (auto) with --detection.prompt_candidates >= 1."
            )
        if self.max_attempts < 1:
            problems.append("--max_attempts must be >= 1.")
        if self.dilation_kernel < 1:
            problems.append("--dilation_kernel must be >= 1 (1 disables dilation).")
        if not 0 < self.detection.max_area_fraction <= 1 or not 0 < self.detection.background_max_area_fraction <= 1:
            problems.append("--detection.*max_area_fraction must lie in (0, 1].")
        problems += self._executor_problems()
        if self.dataset.root and self.output.root:
            src, dst = Path(self.dataset.root).resolve(), Path(self.output.root).resolve()
            if dst == src or src in dst.parents or dst in src.parents:
                problems.append(
                    f"--output.root={dst} overlaps the input dataset {src}; the input is never "
                    "written to, pick a directory outside it."
                )
        if problems:
            raise ValueError("Invalid synthesis config:\n  " + "\n  ".join(problems))

    def _executor_problems(self) -> list[str]:
        ex = self.executor
        if ex is None:
            return []
        problems = []
        if self.shard_index != 0:
            problems.append(
                f"--shard_index={self.shard_index} picks one shard to run by hand; --executor.type={ex.type} runs "
                "every shard (one task each, --num_shards of them) and merges them: drop --shard_index."
            )
        if isinstance(ex, LocalExecutorConfig) and ex.workers < 1:
            problems.append(f"--executor.workers={ex.workers}: the number of shard processes run at once, >= 1.")
        if isinstance(ex, SlurmExecutorConfig):
            if not ex.partition:
                problems.append('--executor.type=slurm needs --executor.partition (sinfo --format="%R" lists them).')
            if ex.workers < 1 and ex.workers != -1:
                problems.append(
                    f"--executor.workers={ex.workers}: the shard jobs run at once, >= 1, or -1 for no limit."
                )
            if ex.cpus_per_task < 1 or ex.mem_per_cpu_gb < 1 or ex.gpus_per_task < 0:
                problems.append(
                    "--executor.cpus_per_task and --executor.mem_per_cpu_gb must be >= 1, "
                    "--executor.gpus_per_task >= 0."
                )
        return problems

    @property
    def camera_list(self) -> list[str]:
        return [c.strip() for c in self.cameras.split(",") if c.strip()]

    @property
    def stream_list(self) -> list[str]:
        return [s.strip() for s in self.streams.split(",") if s.strip()]

    @property
    def work_dir(self) -> Path:
        return Path(self.output.work_dir) if self.output.work_dir else Path(f"{self.output.root.rstrip('/')}.work")

    @property
    def output_repo_id(self) -> str:
        return self.output.repo_id or f"{self.dataset.repo_id}_tag"

    def fingerprint(self) -> dict:
        """Everything that changes results; a resumed run must match the run it continues."""
        d = asdict(self)
        d["output"] = {"root": str(Path(self.output.root).resolve())}
        if self.dataset.root:
            d["dataset"]["root"] = str(Path(self.dataset.root).resolve())
        d["parse"].pop("cache_path", None)
        d.pop("device", None)
        d.pop("executor", None)  # where the shards run does not change what they produce
        if d["masks"] == "detect":
            d.pop("masks")  # the default, left out so that work dirs of earlier versions still resume
        return d
