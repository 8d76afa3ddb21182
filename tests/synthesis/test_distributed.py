"""``lerobot-tag-synthesize --executor.type=local|slurm``: shards as datatrove tasks, merged with LeRobot's
``aggregate_datasets``. Through the real CLI with the tiny real models: the merged output equals an
unsharded run (features and frame store), a run killed mid-shard resumes without redoing finished
episodes, and the Slurm scripts are built, submitted to a stand-in ``sbatch`` and run the way Slurm runs
them, without a cluster."""

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import dill
import pytest
import torch

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming
from lerobot_tag.datasets.frame_store import FrameStore
from lerobot_tag.synthesis import cli
from lerobot_tag.synthesis.config import (
    DatasetSpec,
    LocalExecutorConfig,
    OutputSpec,
    SlurmExecutorConfig,
    SynthesizeConfig,
)
from lerobot_tag.synthesis.distributed import run_distributed
from lerobot_tag.synthesis.shard_merge import merge_shards

CAM = "observation.images.front"
STREAMS = [naming.erased_key(CAM), naming.target_mask_key(CAM), naming.background_key(CAM)]
BIN = Path(sys.executable).parent


@pytest.fixture(autouse=True)
def _keep_environ():
    """datatrove sets DATATROVE_* variables in the process that runs a task; keep them out of other tests."""
    saved = dict(os.environ)
    yield
    os.environ.clear()
    os.environ.update(saved)


def args_for(tiny_dirs, source, out, *extra):
    return [
        "--dataset.repo_id=local/toy_source",
        f"--dataset.root={source}",
        f"--output.root={out}",
        "--output.repo_id=local/toy_tag",
        "--cameras=front",
        "--verify.enabled=false",
        "--parse.max_new_tokens=6",
        "--detection.max_boxes=2",
        f"--models.vlm={tiny_dirs['vlm']}",
        f"--models.detector={tiny_dirs['detector']}",
        f"--models.tracker={tiny_dirs['tracker']}",
        "--device=cpu",
        *extra,
    ]


def synthesize(args):
    """The console script's function in this process (``parser.wrap`` reads ``sys.argv``)."""
    old = sys.argv
    sys.argv = ["lerobot-tag-synthesize", *args]
    try:
        return cli.synthesize()
    finally:
        sys.argv = old


@pytest.fixture(scope="module")
def single_run(tiny_dirs, toy_source, tmp_path_factory):
    """The reference: one unsharded run, in this process, streams as features."""
    out = tmp_path_factory.mktemp("single") / "out"
    assert synthesize(args_for(tiny_dirs, toy_source, out))["summary"]["kept"] == 3
    return out


def assert_same_dataset(ref_root, got_root, ref_episodes=(0, 1, 2), store=False):
    """``got`` holds ``ref``'s episodes ``ref_episodes`` in this order: every frame, every feature, and the
    counterfactual streams (as features, or with ``store`` in the frame store at the merged indices)."""
    ref, got = LeRobotDataset("local/ref", root=ref_root), LeRobotDataset("local/got", root=got_root)
    assert got.meta.total_episodes == len(ref_episodes)
    keys = [k for k in ref.meta.features if not (store and k in STREAMS) and k not in ("index", "episode_index")]
    assert set(got.meta.features) == set(ref.meta.features) - (set(STREAMS) if store else set())
    want = {k: [] for k in STREAMS}
    got_index = 0
    for new_ep, ep in enumerate(ref_episodes):
        r_from, r_to = ref.meta.episodes[ep]["dataset_from_index"], ref.meta.episodes[ep]["dataset_to_index"]
        assert got.meta.episodes[new_ep]["length"] == r_to - r_from
        for i in range(r_from, r_to):
            a, b = ref[i], got[got_index]
            assert int(b["episode_index"]) == new_ep and int(b["index"]) == got_index
            for k in [*keys, "task"]:
                assert torch.equal(a[k], b[k]) if isinstance(a[k], torch.Tensor) else a[k] == b[k], (i, k)
            for k in STREAMS:
                want[k].append(a[k])
            got_index += 1
    assert got_index == got.meta.total_frames
    if store:
        frames = FrameStore(got_root)
        episodes = [int(e) for e in got.hf_dataset["episode_index"][:]]
        states = torch.stack(got.hf_dataset["observation.state"][:])
        for k in STREAMS:
            assert torch.equal(frames.read(k, episodes, list(range(got_index)), states=states), torch.stack(want[k])), k


@pytest.mark.slow
def test_local_executor_two_workers_equals_the_unsharded_run(tiny_dirs, toy_source, single_run, tmp_path):
    out = tmp_path / "out"
    args = args_for(tiny_dirs, toy_source, out, "--num_shards=2", "--executor.type=local", "--executor.workers=2")
    report = synthesize(args)
    assert_same_dataset(single_run, out)

    logs = tmp_path / "out.work" / "datatrove"
    assert sorted(p.name for p in (logs / "shards" / "completions").iterdir()) == ["00000", "00001"]
    assert [s["episodes"] for s in report["shards"]] == [[0, 1], [2]]
    assert [e["output_episode_index"] for e in report["episodes"]] == [0, 1, 2]
    assert report["summary"]["kept"] == 3 and report["executor"] == "local"
    assert json.loads((out / "synthesis_report.json").read_text()) == report
    # each task's log has the runner's messages (forwarded to datatrove's loguru)
    assert "shard 1/2: 1 episodes, 0 already finished" in (logs / "shards" / "logs" / "task_00001.log").read_text()

    stamp = (out / "synthesis_report.json").stat().st_mtime_ns
    assert synthesize(args) == report  # a finished run is left as it is
    assert (out / "synthesis_report.json").stat().st_mtime_ns == stamp


@pytest.mark.slow
def test_a_killed_run_resumes_without_redoing_finished_episodes(tiny_dirs, toy_source, single_run, tmp_path):
    """SIGKILL to the whole run (the CLI, datatrove's pool and its workers) right after shard 0 finished its
    first episode; the rerun skips the completed task, resumes the other and renumbers the frame store."""
    out, work = tmp_path / "out", tmp_path / "out.work"
    args = args_for(
        tiny_dirs,
        toy_source,
        out,
        "--num_shards=2",
        "--executor=local",
        "--executor.workers=2",
        "--output.stream_storage=sidecar",
    )
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}

    def start(name):
        log = open(tmp_path / name, "w")  # noqa: SIM115 (closed by the caller)
        return subprocess.Popen(
            [str(BIN / "lerobot-tag-synthesize"), *args],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        ), log

    proc, log = start("first.log")
    first = work / "shards" / "shard-00000.work" / "episodes" / "ep_000000.json"
    deadline = time.time() + 120
    while not first.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    log.close()
    assert first.exists(), (tmp_path / "first.log").read_text()[-3000:]
    assert not out.exists(), "killed before the merge, so no output may exist yet"
    completions = work / "datatrove" / "shards" / "completions"
    done_before = sorted(p.name for p in completions.iterdir()) if completions.exists() else []
    assert "00000" not in done_before
    staged = {p: p.stat().st_mtime_ns for p in work.glob("shards/*.work/episodes/ep_*")}
    shard0_done = len(list((work / "shards" / "shard-00000.work" / "episodes").glob("*.json")))  # 1 unless slow

    proc, log = start("second.log")
    assert proc.wait(timeout=240) == 0, (tmp_path / "second.log").read_text()[-3000:]
    log.close()
    assert {p: p.stat().st_mtime_ns for p in staged} == staged  # nothing finished was redone
    task0 = (work / "datatrove" / "shards" / "logs" / "task_00000.log").read_text()
    assert f"shard 0/2: 2 episodes, {shard0_done} already finished" in task0
    if "00001" in done_before:
        assert "Skipping 1 already completed tasks" in (tmp_path / "second.log").read_text()
    assert_same_dataset(single_run, out, store=True)


def test_empty_shards_and_chosen_episodes_merge(scripted, toy_source, tmp_path, monkeypatch):
    """4 shards for 2 chosen episodes, so two shards have none (aggregate_datasets cannot read those), one
    worker (the tasks run in this process, so scripted stages stand in for the models), frame store."""
    from lerobot_tag.synthesis import runner

    from .test_runner import Counting, config

    monkeypatch.setattr(runner, "build_synthesizer", lambda cfg, cache: Counting(scripted))
    ref = tmp_path / "ref"
    runner.run(config(toy_source, ref))
    out = tmp_path / "out"
    report = synthesize(
        [
            "--dataset.repo_id=local/toy_source",
            f"--dataset.root={toy_source}",
            f"--output.root={out}",
            "--cameras=front",
            "--dataset.episodes=[0,2]",
            "--num_shards=4",
            "--executor.type=local",
            "--output.stream_storage=sidecar",
        ]
    )
    assert [s["episodes"] for s in report["shards"]] == [[0], [2], [], []]
    assert [e["output_episode_index"] for e in report["episodes"]] == [0, 1]
    assert_same_dataset(ref, out, ref_episodes=(0, 2), store=True)


def fake_slurm(tmp_path, monkeypatch):
    """``sbatch`` that records its arguments and script and answers with job ids 101, 102, ...; and
    ``scontrol show hostnames`` for a job's node list. Put first on PATH."""
    bin_dir = tmp_path / "fake_bin"
    bin_dir.mkdir()
    calls = tmp_path / "sbatch_calls"
    calls.mkdir()
    (bin_dir / "sbatch").write_text(
        "#!/bin/bash\n"
        f"n=$(( $(ls {calls} | grep -c args) + 101 ))\n"
        f'printf "%s\\n" "$@" > {calls}/$n.args\n'
        f'cp "${{@: -1}}" {calls}/$n.sh\n'
        'echo "Submitted batch job $n"\n'
    )
    (bin_dir / "scontrol").write_text("#!/bin/bash\necho localhost\n")
    for f in bin_dir.iterdir():
        f.chmod(f.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    return calls


SLURM = [
    "--num_shards=2",
    "--executor.type=slurm",
    "--executor.partition=gpu-a100",
    "--executor.cpus_per_task=6",
    "--executor.gpus_per_task=1",
    "--executor.mem_per_cpu_gb=3",
    "--executor.time=02:30:00",
    "--executor.workers=2",
    '--executor.sbatch_args={"account": "proj42"}',
]


def test_slurm_dry_run_writes_the_sbatch_scripts_and_submits_nothing(
    tiny_dirs, toy_source, tmp_path, monkeypatch, capsys
):
    calls = fake_slurm(tmp_path, monkeypatch)
    logs = tmp_path / "slurm_logs"
    out = tmp_path / "out"
    assert (
        synthesize(
            args_for(tiny_dirs, toy_source, out, *SLURM, f"--executor.logs_dir={logs}", "--executor.dry_run=true")
        )
        is None
    )
    assert list(calls.iterdir()) == [] and not out.exists()

    shard_script = (logs / "shards" / "launch_script.slurm").read_text()
    for line in (
        "#SBATCH --partition=gpu-a100",
        "#SBATCH --cpus-per-task=6",
        "#SBATCH --gpus=1",
        "#SBATCH --mem-per-cpu=3G",
        "#SBATCH --time=02:30:00",
        "#SBATCH --array=0-1%2",
        "#SBATCH --account=proj42",
        "#SBATCH --job-name=lerobot_tag_synthesize",
        f"#SBATCH --output={logs}/shards/slurm_logs/%A_%a.out",
        f"launch_pickled_pipeline {logs}/shards/executor.pik",
    ):
        assert line in shard_script, line
    if sys.prefix != sys.base_prefix:
        assert f"source {sys.prefix}/bin/activate" in shard_script
    merge_script = (logs / "merge" / "launch_script.slurm").read_text()
    assert "#SBATCH --array=0-0" in merge_script and "--gpus" not in merge_script
    assert "#SBATCH --job-name=lerobot_tag_synthesize_merge" in merge_script
    printed = capsys.readouterr().out
    assert f"sbatch --export=ALL,RUN_OFFSET=0 {logs}/shards/launch_script.slurm" in printed
    assert "--dependency=afterok" in printed and f"{logs}/merge/launch_script.slurm" in printed

    with open(logs / "shards" / "executor.pik", "rb") as f:
        executor = dill.load(f)
    assert executor.world_size == 2 and Path(executor.pipeline[0].cfg.output.root) == out.resolve()
    assert json.loads((logs / "shards" / "ranks_to_run.json").read_text()) == [0, 1]

    # the run's settings are recorded: a changed rerun is refused before anything is submitted
    with pytest.raises(ValueError, match="different settings.*max_attempts"):
        synthesize(
            args_for(
                tiny_dirs,
                toy_source,
                out,
                *SLURM,
                f"--executor.logs_dir={logs}",
                "--executor.dry_run=true",
                "--max_attempts=5",
            )
        )


@pytest.mark.slow
def test_slurm_jobs_run_the_pickled_pipeline_like_slurm_does(tiny_dirs, toy_source, single_run, tmp_path, monkeypatch):
    """The dry run's files, run as Slurm runs them: each array task loads ``executor.pik`` with
    ``SLURM_ARRAY_TASK_ID`` set (both at once, as ``launch_pickled_pipeline``), then the merge job's
    executor (in this process, which spares an import of torch); the result equals the unsharded run."""
    fake_slurm(tmp_path, monkeypatch)
    logs, out = tmp_path / "logs", tmp_path / "out"
    synthesize(
        args_for(
            tiny_dirs,
            toy_source,
            out,
            *SLURM,
            f"--executor.logs_dir={logs}",
            "--executor.dry_run=true",
            "--executor.cpus_per_task=1",
        )
    )  # the two jobs share this machine's cores

    def job(executor, task):
        env = {**os.environ, "SLURM_ARRAY_TASK_ID": str(task), "SLURM_NODELIST": "node1", "SLURM_JOB_ID": "7"}
        return subprocess.Popen(
            [str(BIN / "launch_pickled_pipeline"), str(logs / executor / "executor.pik")],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )

    array = [job("shards", 0), job("shards", 1)]
    for p in array:
        output = p.communicate(timeout=240)[0]
        assert p.returncode == 0, output[-3000:]
    for key, value in {"SLURM_ARRAY_TASK_ID": "0", "SLURM_NODELIST": "node1", "SLURM_JOB_ID": "8"}.items():
        monkeypatch.setenv(key, value)
    with open(logs / "merge" / "executor.pik", "rb") as f:
        dill.load(f).run()
    assert sorted(p.name for p in (logs / "shards" / "completions").iterdir()) == ["00000", "00001"]
    assert_same_dataset(single_run, out)


def test_slurm_submits_the_merge_after_the_shard_array(tiny_dirs, toy_source, tmp_path, monkeypatch, capsys):
    calls = fake_slurm(tmp_path, monkeypatch)
    out = tmp_path / "out"
    assert synthesize(args_for(tiny_dirs, toy_source, out, *SLURM)) is None
    submitted = {p.stem: p.read_text() for p in calls.glob("*.args")}
    scripts = {p.stem: p.read_text() for p in calls.glob("*.sh")}
    jobs = {
        name: j
        for j, s in scripts.items()
        if "launch_pickled_pipeline" in s  # not datatrove's stats jobs
        for name in ("lerobot_tag_synthesize", "lerobot_tag_synthesize_merge")
        if f"#SBATCH --job-name={name}\n" in s
    }
    shard_job, merge_job = jobs["lerobot_tag_synthesize"], jobs["lerobot_tag_synthesize_merge"]
    assert "--export=ALL,RUN_OFFSET=0" in submitted[shard_job] and "#SBATCH --gpus=1" in scripts[shard_job]
    assert f"--dependency=afterok:{shard_job}" in submitted[merge_job]
    assert f"submitted the shard array (job {shard_job}) and the merge (job {merge_job})" in capsys.readouterr().out
    assert not out.exists()


def test_bad_executor_settings_name_the_fix(toy_source, tmp_path, capsys, monkeypatch):
    def cfg(executor, **kw):
        return SynthesizeConfig(
            dataset=DatasetSpec(repo_id="local/toy_source", root=str(toy_source)),
            output=OutputSpec(root=str(tmp_path / "o"), **kw.pop("output", {})),
            executor=executor,
            **kw,
        )

    with pytest.raises(ValueError, match="--shard_index=1 picks one shard.*drop --shard_index"):
        cfg(LocalExecutorConfig(), num_shards=2, shard_index=1)
    with pytest.raises(ValueError, match="--executor.workers=0: the number of shard processes"):
        cfg(LocalExecutorConfig(workers=0), num_shards=2)
    with pytest.raises(ValueError, match="needs --executor.partition"):
        cfg(SlurmExecutorConfig(), num_shards=2)
    with pytest.raises(ValueError, match="or -1 for no limit"):
        cfg(SlurmExecutorConfig(partition="p", workers=0), num_shards=2)
    with pytest.raises(ValueError, match="gpus_per_task >= 0"):
        cfg(SlurmExecutorConfig(partition="p", gpus_per_task=-1), num_shards=2)
    # a hand-run shard cannot write a frame store (nothing could merge it); an executor run can
    with pytest.raises(ValueError, match="or run the shards with --executor.type=local"):
        cfg(None, num_shards=2, output={"stream_storage": "sidecar"})
    cfg(LocalExecutorConfig(), num_shards=2, output={"stream_storage": "sidecar"})
    # options of the other executor are parse errors
    with pytest.raises(SystemExit):
        synthesize(
            [
                "--dataset.repo_id=x",
                f"--output.root={tmp_path / 'o'}",
                "--executor.type=local",
                "--executor.partition=gpu",
            ]
        )
    assert "`partition` are not valid for LocalExecutorConfig" in capsys.readouterr().err
    assert cli.executor_shorthand(["--executor=slurm", "--executor.partition=p"]) == [
        "--executor.type=slurm",
        "--executor.partition=p",
    ]
    with pytest.raises(RuntimeError, match="shard 0 .* is not finished.*Rerun the same command"):
        merge_shards(cfg(LocalExecutorConfig(), num_shards=2))
    monkeypatch.setenv("PATH", str(tmp_path / "no_slurm_here"))
    with pytest.raises(RuntimeError, match="sbatch was not found.*--executor.dry_run=true"):
        run_distributed(cfg(SlurmExecutorConfig(partition="p"), num_shards=2))
