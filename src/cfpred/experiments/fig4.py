"""``cfpred experiment fig4``: a Fig. 4 panel's grid (arms x seeds), one Ray task per run, resumable.

Layout: the runs train in ``OUT/panel_X/ARM/seed_S`` (checkpoints, replay buffers: not to be committed);
each finished run's small files (``config.json``, ``episodes.csv``, ``eval.csv``, ``summary.json``) are
copied to ``RESULTS/panel_X/ARM/seed_S``, from which :func:`cfpred.experiments.aggregate.panel_report`
builds the table, the verdicts and ``RESULTS/panel_X/panel.png``. A run whose ``summary.json`` exists is
never redone; an interrupted one resumes from its checkpoint (``train-policy --resume``), so a panel can be
run in parts, across days and machines. A run that another panel has already archived under ``RESULTS`` (the
same settings on the same inputs, e.g. D's runs with force are B's) is copied from there, not rerun.

Every run is the profile's online run (its budget, learner and prior data) with the arm's settings on top,
synchronous (one CPU per task), on the GVF and dataset in ``OFFLINE`` (built with the profile if missing);
an arm whose state reads a representation model (``classifier_features``, ``pose_features``) gets
``OFFLINE/classifier`` or ``OFFLINE/pose``, trained on that dataset first if missing.
Ray starts a local cluster for the job unless ``address`` names a running one; each task pins itself to a
free core (:func:`cfpred.threads.claim_core`) with one torch and one XLA thread.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import shutil
import socket
import time
from pathlib import Path
from typing import Any

from cfpred.experiments.aggregate import panel_report
from cfpred.experiments.panels import PANEL_STEPS, Arm, chosen_arms, panel_named
from cfpred.experiments.pipeline import PROFILES, dataset_stage, gvf_stage, profile_policy_config
from cfpred.files import atomic_path, directory_lock
from cfpred.progress import Progress
from cfpred.rl.run_dir import CONFIG_FILE, EPISODES_FILE, EVAL_FILE, SUMMARY_FILE, input_provenance

logger = logging.getLogger(__name__)

ARCHIVED_FILES = (CONFIG_FILE, EPISODES_FILE, EVAL_FILE, SUMMARY_FILE)
"""What of a finished run is kept under ``RESULTS``: no replay buffer, checkpoint or model."""
WAIT_SECONDS = 1.0
"""How long the job waits for a run to finish before it looks at its signals again (Ctrl-C, kill -INT)."""
RUNNING_REPORT_SECONDS = 300.0
"""How often the job logs where each unfinished run stands (between the lines of finished runs)."""


def running_text(runs: dict[tuple[str, int], tuple[Path, int]]) -> str:
    """Where each unfinished run stands: ``"running: psi seed 0 at 20,113 of 100,000 steps; ..."``, from
    the episodes each run's last checkpoint logged ("not at its first checkpoint" before one), and
    ``"waiting: ..."`` for the runs that have no run directory yet (no CPU of the cluster free for them; a
    run left by an earlier job shows its checkpoint's steps while it waits)."""
    from cfpred.rl.run_dir import RunFileError, read_episodes

    running, waiting = [], []
    for (arm, seed), (run_dir, budget) in sorted(runs.items()):
        if not run_dir.is_dir():
            waiting.append(f"{arm} seed {seed}")
            continue
        try:
            episodes = read_episodes(run_dir) if (run_dir / EPISODES_FILE).is_file() else []
        except RunFileError:  # being rewritten at this moment: the next report reads it
            episodes = []
        where = f"at {episodes[-1].step:,} of {budget:,} steps" if episodes else "not at its first checkpoint"
        running.append(f"{arm} seed {seed} {where}")
    lines = [f"running: {'; '.join(running)}"] if running else []
    if waiting:
        lines.append(f"waiting: {', '.join(waiting)}")
    return "; ".join(lines)


@dataclasses.dataclass(frozen=True)
class PanelJob:
    """One panel run: what to run and where.

    Attributes:
        panel: The panel's letter.
        out: Where the runs train.
        results: Where finished runs' small files go (commit this).
        seeds: The seeds of every arm.
        steps: Online steps per run.
        offline: Directory with ``dataset/`` and ``gvf/``; None builds ``OUT/offline`` with the profile.
            With ``offline_per_seed``, the directory of the seeds' stages instead (None: ``OUT``).
        offline_per_seed: Seed ``S`` of every arm learns on its own offline stage, ``OFFLINE/offline_S``
            (the profile's dataset, GVF and, for the arms that read one, representation models, all of
            pipeline seed ``S``, built if missing and shared by that seed's arms), so that the intervals
            hold the offline stage's variance; False: every seed on one stage (pipeline seed 0).
        arms: The arms to run; None runs all of the panel's.
        address: A running Ray cluster's address; None starts a local one.
        num_cpus: CPUs of the local cluster (None: all of this machine's).
        profile: The profile whose online run every arm starts from.
    """

    panel: str
    out: Path
    results: Path
    seeds: tuple[int, ...] = (0, 1, 2)
    steps: int = PANEL_STEPS
    offline: Path | None = None
    arms: tuple[str, ...] | None = None
    address: str | None = None
    num_cpus: int | None = None
    profile: str = "paper"
    offline_per_seed: bool = False


def _train_run(config_fields: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """One run, in a Ray worker: pins itself to a free core with one thread, then trains or resumes."""
    from cfpred.threads import claim_core, use_available_cores

    claim_core()
    use_available_cores()
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.train import train_policy

    path = Path(run_dir)
    config = PolicyTrainConfig(**config_fields)
    return train_policy(config, path, resume=(path / CONFIG_FILE).exists(), progress=False)


def _archive(run_dir: Path, destination: Path) -> None:
    """Copies a finished run's small files, ``summary.json`` last, so that a copy with it is whole."""
    destination.mkdir(parents=True, exist_ok=True)
    for name in ARCHIVED_FILES:
        if (run_dir / name).is_file():
            with atomic_path(destination / name) as staged:
                shutil.copyfile(run_dir / name, staged)


class PanelRunsFailedError(RuntimeError):
    """Some of a panel's runs failed; the others finished and were archived.

    Attributes:
        report: The panel's report over the runs that finished.
        failures: One line per failed run: its arm, seed and error.
    """

    def __init__(self, report: str, failures: list[str]) -> None:
        super().__init__(f"{len(failures)} run(s) failed:\n" + "\n".join(failures))
        self.report, self.failures = report, failures


def finished_twin(results: Path, config: Any, archived: Path) -> Path | None:
    """A finished run archived under ``results`` (any panel but ``archived`` itself) that is the run
    ``config`` makes (:func:`cfpred.rl.train.describes_run`), or None.

    Panels share arms (D's runs with force are B's oracle and auxiliary runs on [psi, F]); training is
    deterministic in its seed, so such a run's files are the ones a rerun would write, at no cost.
    """
    from cfpred.rl.run_dir import describes_run, run_identity

    identity = run_identity(config)
    for config_file in sorted(results.glob("panel_*/*/seed_*/config.json")):
        run = config_file.parent
        finished = run.resolve() != archived.resolve() and (run / SUMMARY_FILE).is_file()
        if finished and describes_run(json.loads(config_file.read_text()), identity):
            return run
    return None


def check_ray_address(address: str, timeout: float = 5.0) -> None:
    """Refuses a Ray address that does not answer, before anything starts.

    Raises:
        ValueError: ``address`` is not ``host:port`` (or ``ray://host:port``), or nothing listens there.
    """
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"the Ray address must be host:port or ray://host:port, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as error:
        raise ValueError(f"no Ray cluster answers at {address} ({error}); start one with `ray start --head`") from error


def _offline_stage(directory: Path, profile_name: str, seed: int) -> tuple[Path, Path]:
    """The GVF and dataset directories of pipeline seed ``seed``'s offline stage in ``directory``, built (or
    resumed) with the profile where missing."""
    profile = PROFILES[profile_name]
    gvf_stage(directory, dataset_stage(directory, profile, seed=seed), profile, seed=seed)
    return directory / "gvf", directory / "dataset"


def offline_stages(job: PanelJob) -> dict[int, tuple[Path, Path]]:
    """Each seed's (GVF, dataset) directories: one stage for all seeds (``job.offline``, else built as
    pipeline seed 0 in ``OUT/offline``), or with ``job.offline_per_seed`` stage ``offline_S`` per seed,
    built one after another before any run starts.

    Raises:
        ValueError: a given ``job.offline`` lacks ``gvf/model.pt`` or ``dataset/``.
    """
    if job.offline_per_seed:
        root = Path(job.offline or job.out)
        stages = {}
        for seed in job.seeds:
            logger.info("offline stage of seed %d: %s", seed, root / f"offline_{seed}")
            stages[seed] = _offline_stage(root / f"offline_{seed}", job.profile, seed)
        return stages
    if job.offline is None:
        gvf_dir, dataset_dir = _offline_stage(job.out / "offline", job.profile, 0)
    else:
        gvf_dir, dataset_dir = job.offline / "gvf", job.offline / "dataset"
        if not (gvf_dir / "model.pt").is_file() or not dataset_dir.is_dir():
            raise ValueError(f"{job.offline} must hold gvf/model.pt and dataset/ (a pipeline's output), it does not")
    return dict.fromkeys(job.seeds, (gvf_dir, dataset_dir))


def representation_dir(arm: Arm, dataset_dir: Path) -> Path | None:
    """``OFFLINE/KIND`` for an arm whose state reads a representation model (trained first if missing)."""
    from cfpred.rl.states import STATES, ImageModelFeatures

    provider = STATES[arm.overrides.get("state", "psi")]
    if not issubclass(provider, ImageModelFeatures):
        return None
    kind = provider.kind
    directory = dataset_dir.parent / kind
    if not (directory / "model.pt").is_file():
        from cfpred.data import load_dataset
        from cfpred.representations.config import RepresentationTrainConfig
        from cfpred.representations.train import describe, train_representation

        logger.info("training the %s representation into %s", kind, directory)
        figures = train_representation(
            load_dataset(dataset_dir), directory, RepresentationTrainConfig(kind=kind), str(dataset_dir)
        )
        logger.info("%s", describe(figures))
    return directory


def run_configs(
    job: PanelJob, arms: tuple[Arm, ...], stages: dict[int, tuple[Path, Path]]
) -> dict[tuple[str, int], Any]:
    """Every run's ``PolicyTrainConfig`` by (arm, seed), on its seed's offline stage (:func:`offline_stages`):
    validated, so that a bad one stops the job first."""
    profile = PROFILES[job.profile]
    configs = {}
    for seed, (gvf_dir, dataset_dir) in stages.items():
        profile_interval = profile_policy_config(profile, gvf_dir, dataset_dir, seed=seed).eval_interval
        for arm in arms:
            model = representation_dir(arm, dataset_dir)
            configs[(arm.name, seed)] = profile_policy_config(
                profile,
                gvf_dir,
                dataset_dir,
                seed,
                steps=arm.budget(job.steps),
                parallel=False,
                checkpoint_interval=min(5_000, job.steps),
                eval_interval=min(profile_interval, job.steps),
                state_model=None if model is None else str(model),
                **arm.overrides,
            )
    return {(arm.name, seed): configs[(arm.name, seed)] for arm in arms for seed in stages}


def check_archives_share_the_stages(configs: dict[tuple[str, int], Any], results: Path) -> None:
    """Refuses a job whose seed already has archived runs (of any of the panel's arms) on another GVF than the
    seed's stage holds now: a stage built again can differ (stage 3 and 4 of the paper profile did on a machine
    of another kind), and the report would refuse to set the new runs beside the old ones only after they ran
    (:func:`cfpred.experiments.aggregate.check_one_stage_per_seed`).

    Raises:
        ValueError: naming each archived run, its GVF hash and the stage's; before anything runs.
    """
    stage_hashes: dict[int, tuple[str, str]] = {}
    for (_, seed), config in configs.items():
        if config.gvf_dir and seed not in stage_hashes:
            stage_hashes[seed] = (str(config.gvf_dir), input_provenance(config)["gvf_model_hash"])
    mismatched = []
    for seed, (gvf_dir, stage_hash) in stage_hashes.items():
        for config_file in sorted(results.glob(f"*/seed_{seed}/{CONFIG_FILE}")):
            archived = json.loads(config_file.read_text()).get("gvf_model_hash")
            if (config_file.parent / SUMMARY_FILE).is_file() and archived not in (None, stage_hash):
                mismatched.append(f"{config_file.parent} learned on GVF {archived}, {gvf_dir} is GVF {stage_hash}")
    if mismatched:
        raise ValueError(
            "archived runs learned on another offline stage than the one their seed reads now (built again, on "
            "another kind of machine?): " + "; ".join(mismatched) + ". A seed's arms must share its stage: "
            "run them on the stage they learned on (--offline), or move those archives aside to run them again"
        )


def run_panel(job: PanelJob) -> str:
    """Runs the job's missing runs on Ray, archives every finished one, and returns the panel's report.

    Raises:
        ValueError: an unknown panel or arm, an arm whose state or reward does not exist yet, a bad setting,
            a missing offline stage, archived runs of another stage (:func:`check_archives_share_the_stages`)
            or a Ray address that does not answer; all before any run starts.
        DirectoryLockedError: another process is running this panel into ``job.out``.
        PanelRunsFailedError: some runs failed (the others finished; the error holds the report).
    """
    panel = panel_named(job.panel)
    arms = chosen_arms(panel, job.arms)
    if job.profile not in PROFILES:
        raise ValueError(f"unknown profile {job.profile!r}; choose one of {', '.join(PROFILES)}")
    if job.address is not None:
        if job.num_cpus is not None:
            raise ValueError("--num-cpus sizes a local cluster; a running one (--address) has its own CPUs")
        check_ray_address(job.address)
    configs = run_configs(job, arms, offline_stages(job))
    out, results = Path(job.out) / f"panel_{job.panel}", Path(job.results) / f"panel_{job.panel}"
    check_archives_share_the_stages(configs, results)
    with directory_lock(out):
        failures = _run_missing(job, configs, out, results)
    report = panel_report(panel, results, job.steps, plot=results / "panel.png")
    if failures:
        raise PanelRunsFailedError(report, failures)
    return report


def _run_missing(job: PanelJob, configs: dict[tuple[str, int], Any], out: Path, results: Path) -> list[str]:
    """Archives the finished runs and runs the others on Ray (under the panel's lock); returns one line per
    run that failed (the others run to their end, and a failed run resumes from its last checkpoint when the
    panel is run again)."""
    import ray

    from cfpred.rl.run_dir import finished_summary

    pending, failures = {}, []
    for (arm, seed), config in configs.items():
        run_dir, archived = out / arm / f"seed_{seed}", results / arm / f"seed_{seed}"
        if (archived / SUMMARY_FILE).is_file():
            continue
        if finished_summary(run_dir) is not None:  # finished, but stopped before its files were archived
            _archive(run_dir, archived)
        elif (twin := finished_twin(results.parent, config, archived)) is not None:
            _archive(twin, archived)
            logger.info("%s seed %s: the run of %s, taken from there", arm, seed, twin.relative_to(results.parent))
        else:
            pending[(arm, seed)] = (dataclasses.asdict(config), str(run_dir))
    logger.info("panel %s: %d of %d runs finished", job.panel, len(configs) - len(pending), len(configs))
    progress = Progress(logger, len(configs), "runs", already=len(configs) - len(pending))
    if pending:
        ray.init(address=job.address, num_cpus=job.num_cpus, include_dashboard=False, log_to_driver=False)
        try:
            task = ray.remote(num_cpus=1, max_calls=1)(_train_run)
            futures = {task.remote(*arguments): key for key, arguments in pending.items()}
            last_report = time.monotonic()
            while futures:
                # A timeout, so that Python sees a SIGINT sent to this process alone (ray.wait blocks in C++).
                done, _ = ray.wait(list(futures), timeout=WAIT_SECONDS)
                if time.monotonic() - last_report >= RUNNING_REPORT_SECONDS:
                    last_report = time.monotonic()
                    running = {key: (out / key[0] / f"seed_{key[1]}", configs[key].steps) for key in futures.values()}
                    logger.info(running_text(running))
                if not done:
                    continue
                arm, seed = futures.pop(done[0])
                try:
                    summary = ray.get(done[0])
                except ray.exceptions.RayTaskError as error:  # one run's failure must not stop the others
                    cause = str(error.cause) if error.cause is not None else str(error).splitlines()[-1]
                    failures.append(f"{arm} seed {seed}: {type(error.cause).__name__}: {cause}")
                    progress.step(f"{failures[-1]} (the other runs go on)")
                    continue
                _archive(out / arm / f"seed_{seed}", results / arm / f"seed_{seed}")
                progress.step(f"{arm} seed {seed}: final rate {summary['final_success_rate_100']:.2f}")
        finally:
            ray.shutdown()
    return failures


def recheck_run(archived: Path, steps: int, out: Path) -> dict[str, Any]:
    """Trains an archived run's first ``steps`` steps again with this code, into ``out``, and compares its
    episodes with the archive's: whether results made by earlier code (or another machine) still hold.

    Returns:
        ``episodes`` (how many the rerun played), ``identical`` (whether each equals the archive's
        episode of the same index) and ``first_difference`` (that index, or None).

    Raises:
        ValueError: ``archived`` is not a finished run's archive, or ``steps`` is beyond its budget.
        FileExistsError: ``out`` already holds a run.
    """
    from cfpred.rl.config import PolicyTrainConfig
    from cfpred.rl.run_dir import read_episodes
    from cfpred.rl.train import train_policy

    if not (archived / SUMMARY_FILE).is_file() or not (archived / CONFIG_FILE).is_file():
        raise ValueError(f"{archived} is not a finished run's archive (config.json and summary.json)")
    config = PolicyTrainConfig(**json.loads((archived / CONFIG_FILE).read_text())["config"])
    if not 1 <= steps <= config.steps:
        raise ValueError(f"steps must be in [1, {config.steps}] (the run's budget), got {steps}")
    train_policy(dataclasses.replace(config, steps=steps), out, progress=False)
    rerun, original = read_episodes(out), read_episodes(archived)
    first = next((i for i, row in enumerate(rerun) if i >= len(original) or row != original[i]), None)
    return {"episodes": len(rerun), "identical": first is None, "first_difference": first}
