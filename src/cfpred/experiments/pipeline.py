"""``cfpred pipeline``: collect -> train GVF -> train SAC -> evaluate -> report, each stage resumable.

Layout of ``OUT``: ``dataset/`` (Minari), ``gvf/`` (model), ``policy/`` (run directory), and ``report/``
with ``success_rate.png``, ``rollout.gif``, ``gvf_evaluation.json`` and ``summary.json``. A stage whose
output already exists and is valid is skipped; an interrupted one resumes from its own checkpoint.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from cfpred.data.config import CollectionConfig
from cfpred.files import directory_lock, write_json
from cfpred.gvf.config import GVFTrainConfig
from cfpred.manifest import check_manifest, claim_output, read_manifest, write_manifest
from cfpred.rl.run_dir import read_episodes, read_evaluations
from cfpred.seeding import stream_seed

logger = logging.getLogger(__name__)

if TYPE_CHECKING:
    from cfpred.data import OfflineDataset
    from cfpred.rl.config import PolicyTrainConfig

ProfileName = Literal["quick", "paper"]


@dataclasses.dataclass(frozen=True)
class PipelineProfile:
    """Every stage's settings: the configs the stages run with, and the sizes of the report's GVF evaluation.

    The configs hold only what a profile changes from their defaults, so that a default is written once (in
    the config). A pipeline seed replaces the collection's and the GVF training's seeds and seeds the online
    run.

    Attributes:
        collection: The offline collection (``CollectionConfig``); its ``randomize_slot`` also decides the
            online env's slot (False: the protocol of the paper's real-world training, the slot fixed).
        gvf: The GVF training (``GVFTrainConfig``); it checkpoints every third of its steps, at most 1000 apart.
        policy: ``PolicyTrainConfig`` fields the online stage sets beyond their defaults (the budget, and the
            learner chosen by the sweep in ``docs/online_learning.md``).
        eval_states: Held-out states of the GVF evaluation.
        eval_rollouts: Demon rollouts per state.
        eval_horizon: Steps per rollout.
        prior_data: Prefill the online replay buffer with the offline dataset's transitions.
        parallel: Run the online learner in its own process on a second core, when this process may use two
            cores or more (``PolicyTrainConfig.parallel``); on one core the stage runs synchronously.
    """

    collection: CollectionConfig
    gvf: GVFTrainConfig
    policy: dict[str, Any]
    eval_states: int
    eval_rollouts: int
    eval_horizon: int
    prior_data: bool = False
    parallel: bool = True


# The online learner both profiles use, chosen in docs/online_learning.md (the sweep over 3 seeds, then each
# profile over 5): CrossQ with two gradient steps per env step (8 every 4 steps), the offline runs
# prefilling the replay buffer.
ONLINE_AGENT: dict[str, Any] = {"algo": "crossq", "train_freq": 4, "gradient_steps": 8}

DEFAULT_PROFILE: ProfileName = "quick"
"""What ``make demo`` and ``cfpred pipeline`` run when no profile is named."""
EVALUATION_FILE = "report/gvf_evaluation.json"
"""The pipeline's GVF evaluation, reused by a rerun when its manifest vouches for it."""

PROFILES: dict[str, PipelineProfile] = {
    # About 12 minutes on 2 idle cores (collecting, the GVF, 80k online steps with the learner on the second
    # core; 11.7 minutes for pipeline seed 2, docs/online_learning.md). The paper's 400 runs, but a quarter
    # of them PBVS handing over to the random controller after 10 to 40 steps instead of random from the
    # start, for data around the hole (docs/results.md). Half the paper profile's GVF training (held-out
    # error stops falling near 5k steps).
    "quick": PipelineProfile(
        collection=CollectionConfig(handover_fraction=0.25),
        gvf=GVFTrainConfig(steps=5_000),
        policy={"steps": 80_000, **ONLINE_AGENT},
        eval_states=20,
        eval_rollouts=4,
        eval_horizon=60,
        prior_data=True,
    ),
    # The paper's data: PBVS and random actions until each controller has contributed 20k samples (its Sec. V:
    # "40K offline samples ... PBVS ... and a random action controller, with each contributed 20k samples"),
    # a quarter of the episodes PBVS handing over to the random controller after 10 to 40 steps, so that
    # some random actions start where PBVS goes, around the hole (the paper does not say where its random
    # runs start). On offline stages 5-8 x 3 policy seeds it took the share of runs at 90 % within 25k
    # steps from 0 of 12 to 12 of 12, and stage 9's 3 of 3 (docs/online_learning.md, results/handover_budget);
    # --handover-fraction 0 collects PBVS and random runs as before. 100k online steps.
    "paper": PipelineProfile(
        collection=CollectionConfig(transitions_per_controller=20_000, handover_fraction=0.25),
        gvf=GVFTrainConfig(steps=10_000),
        policy={"steps": 100_000, **ONLINE_AGENT},
        eval_states=100,
        eval_rollouts=16,
        eval_horizon=100,
        prior_data=True,
    ),
}


@contextlib.contextmanager
def _stage(name: str, durations: dict[str, float]) -> Iterator[None]:
    """Prints the stage's name and records how long it took."""
    logger.info("== %s", name)
    start = time.perf_counter()
    yield
    durations[name] = round(time.perf_counter() - start, 1)


def dataset_stage(
    out: Path,
    profile: PipelineProfile,
    seed: int,
    collect_with: Callable[[Path, Any], Any] | None = None,
    name: str = "dataset",
):
    """Loads ``out/NAME``, collecting it first if it is missing: with ``collect_with(path, config)`` when
    given (the protocol's collection on the robot cell), else in the simulator (:func:`cfpred.data.collect`,
    in one process per idle core: :func:`cfpred.threads.thread_count`).

    Raises:
        DatasetError: ``out/NAME`` is unreadable, or was collected with another configuration than this
            profile and seed ask for (an older profile, say): the later stages would silently train on it.
    """
    from cfpred.data import DatasetError, collect, load_dataset
    from cfpred.threads import thread_count

    path = out / name
    config = dataclasses.replace(profile.collection, seed=seed)
    if not path.exists():
        if collect_with is None:
            collect(path, config, workers=thread_count())
        else:
            collect_with(path, config)
    try:
        dataset = load_dataset(path)
    except DatasetError as error:
        raise DatasetError(f"{error}; remove {path} to collect it again") from error
    if "cfpred_collection_config" not in dataset.metadata:
        raise DatasetError(f"{path} lacks its collection config (cfpred_collection_config); remove {path}")
    differences = config.differences_from(dataset.metadata["cfpred_collection_config"])
    if differences:
        listed = ", ".join(f"{key} {found!r} (wanted {wanted!r})" for key, (found, wanted) in differences.items())
        raise DatasetError(
            f"{path} was collected with another configuration than profile and seed ask for: "
            f"{listed}; remove {out} (or use another --out) to run the pipeline afresh"
        )
    return dataset


def gvf_stage(out: Path, dataset, profile: PipelineProfile, seed: int):
    """Loads ``out/gvf``, training (or resuming) it first if it is not complete.

    Raises:
        GVFModelError: the finished model there reads other inputs than the profile's GVF (joints or none).
    """
    from cfpred.gvf import GVFModelError, load, train_gvf

    path = out / "gvf"
    try:
        model = load(path)
    except GVFModelError:
        steps = profile.gvf.steps
        config = dataclasses.replace(profile.gvf, seed=seed, checkpoint_interval=max(1, min(1000, steps // 3)))
        return train_gvf(dataset, path, config, dataset_path=str(out / "dataset")).eval()
    if model.network_config.read_joints != profile.gvf.read_joints:
        reads = "reads" if model.network_config.read_joints else "does not read"
        raise GVFModelError(f"{path} {reads} the joints, unlike this run's GVF: remove it to train it again")
    return model


def profile_policy_config(
    profile: PipelineProfile, gvf_dir: Path, dataset_dir: Path, seed: int, **overrides: Any
) -> PolicyTrainConfig:
    """The online run a profile asks for (its budget, learner and prior data), with ``overrides`` on top.

    ``parallel`` is on where the profile asks for it and this process may use two cores, unless overridden.
    """
    import os

    from cfpred.rl.config import PolicyTrainConfig

    values: dict[str, Any] = {
        "gvf": str(gvf_dir),
        "seed": seed,
        "checkpoint_interval": 5_000,
        "env_kwargs": {} if profile.collection.randomize_slot else {"randomize_slot": False},
        "prior_data": str(dataset_dir) if profile.prior_data else None,
        "parallel": profile.parallel and len(os.sched_getaffinity(0)) >= 2,
        **profile.policy,
    }
    return PolicyTrainConfig(**{**values, **overrides})


def policy_stage(
    path: Path,
    gvf_dir: Path,
    dataset_dir: Path,
    profile: PipelineProfile,
    seed: int,
    dataset: OfflineDataset | None = None,
) -> dict[str, Any]:
    """The summary of the SAC run in ``path``, training (or resuming) it first if it is not complete; its prior
    data (``dataset_dir``'s) taken from ``dataset`` where the caller has it loaded."""
    from cfpred.rl.run_dir import finished_summary
    from cfpred.rl.train import train_policy

    summary = finished_summary(path)
    if summary is not None:
        return summary
    config = profile_policy_config(profile, gvf_dir, dataset_dir, seed)
    resumed = path.is_dir() and read_manifest(path) is not None
    return train_policy(config, path, resume=resumed, prior_dataset=dataset if config.prior_data else None)


ALGORITHM_NAMES = {"sac": "SAC", "crossq": "CrossQ", "tqc": "TQC"}
"""How the learners are written in titles."""


def run_title(config: dict[str, Any]) -> str:
    """``"CrossQ on [psi, F] with the auxiliary reward"``: a run's learner, state and reward, from its config."""
    state = f"[{config['state']}, F]" if config["include_force"] else f"[{config['state']}]"
    return f"{ALGORITHM_NAMES[config['algo']]} on {state} with the {config['reward']} reward"


def psi_check(per_gamma: list[dict[str, Any]]) -> str:
    """One line of the GVF's held-out R^2 per gamma, naming the horizons where psi is worse than a constant.

    The line reports; it does not forecast. Over 8 paper-profile GVFs the held-out R^2 did not rank their
    policies' final success rates (Spearman -0.14 to +0.12 per gamma), and offline stages worse than a
    constant at gammas 0.9 and 0.95 reached 90 % within 25k steps (docs/online_learning.md, "A GVF's own
    figures do not tell its policies' fate"; docs/fig4.md): the held-out states are PBVS's, not where the
    policy goes. So no warning promises slow learning.
    """
    scores = ", ".join(f"{entry['r2']:.2f} at gamma {entry['gamma']:g}" for entry in per_gamma)
    poor = [f"{entry['gamma']:g}" for entry in per_gamma if entry["r2"] < 0]
    if not poor:
        return f"psi on held-out states: R^2 {scores}"
    return (
        f"psi on held-out states: R^2 {scores}; worse than a constant at gamma {', '.join(poor)} on these "
        "dataset states, which has not been found to predict how fast the online stage learns "
        "(docs/online_learning.md)"
    )


def plot_success_curves(runs: dict[str, Path], destination: Path, title: str) -> None:
    """Success rate of the last 100 training episodes against online samples, one line per run directory.

    With a single run, its deterministic evaluations are drawn too.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 3.5), dpi=100)
    for label, policy_dir in runs.items():
        episodes = read_episodes(policy_dir)
        axis.plot(
            [e.step for e in episodes],
            [e.success_rate_100 for e in episodes],
            label=f"{label}: last 100 episodes" if len(runs) == 1 else label,
        )
        evaluations = read_evaluations(policy_dir) if len(runs) == 1 else []
        if evaluations:
            axis.plot(
                [e.step for e in evaluations],
                [e.success_rate for e in evaluations],
                "o--",
                label="deterministic evaluation",
            )
    axis.set_xlabel("online samples")
    axis.set_ylabel("success rate")
    axis.set_ylim(-0.02, 1.02)
    axis.grid(alpha=0.3)
    axis.legend(loc="upper left")
    axis.set_title(title)
    figure.tight_layout()
    figure.savefig(destination)
    plt.close(figure)


def _record_rollout(out: Path, destination: Path, seed: int) -> bool:
    """A deterministic episode of the learned policy, eye-in-hand beside third-person; returns success."""
    from cfpred.episodes import deterministic, run_episode
    from cfpred.rl.train import load_finished_run
    from cfpred.video import rendered_frame, side_by_side, write_video

    _, env, policy = load_finished_run(out / "policy", render_mode="rgb_array")
    frames: list[Any] = []

    def record(*_: Any) -> None:
        frames.append(side_by_side(env.get_wrapper_attr("last_observation")["image"], rendered_frame(env)))

    episode = run_episode(env, deterministic(policy), stream_seed(seed, "report-rollout"), record, record)
    env.close()
    write_video(destination, frames)
    return episode.success


def run_pipeline(out: Path, profile: ProfileName | PipelineProfile = DEFAULT_PROFILE, seed: int = 0) -> dict[str, Any]:
    """Runs every stage into ``out`` (skipping what is done); returns the summary.

    ``profile`` is a name from :data:`PROFILES` or explicit sizes.

    Raises:
        DirectoryLockedError: another process is running a pipeline into ``out``.
    """
    profile_name: str = profile if isinstance(profile, str) else "custom"
    if isinstance(profile, str):
        if profile not in PROFILES:
            raise ValueError(f"unknown profile {profile!r}; choose one of {sorted(PROFILES)}")
        profile = PROFILES[profile]
    out = Path(out)
    with directory_lock(out):
        claim_output(out, "pipeline")
        return _run_stages(out, profile_name, profile, seed)


def _run_stages(out: Path, profile_name: str, profile: PipelineProfile, seed: int) -> dict[str, Any]:
    """:func:`run_pipeline`'s stages, under its lock."""
    from cfpred.gvf.evaluation import evaluate_models

    out.mkdir(parents=True, exist_ok=True)
    manifest = check_manifest(out, "pipeline", finished=None) if read_manifest(out) else None
    if manifest is not None and manifest["finished"]:  # the report is written again: a kill must leave no false digest
        write_manifest(out, "pipeline", [name for name in manifest["files"] if name == EVALUATION_FILE], finished=False)
    report = out / "report"
    report.mkdir(exist_ok=True)
    durations: dict[str, float] = {}
    with _stage("collect", durations):
        dataset = dataset_stage(out, profile, seed)
    with _stage("train-gvf", durations):
        gvf_stage(out, dataset, profile, seed)
    with _stage("evaluate-gvf", durations):  # before the online stage, so that a poor GVF shows before it runs
        evaluation_file = out / EVALUATION_FILE
        if manifest is not None and EVALUATION_FILE in manifest["files"]:  # its digest checked above
            gvf_evaluation = json.loads(evaluation_file.read_text())
        else:
            gvf_evaluation = evaluate_models(
                [out / "gvf"], dataset, profile.eval_states, profile.eval_rollouts, profile.eval_horizon, seed
            )
            write_json(evaluation_file, gvf_evaluation)
            write_manifest(out, "pipeline", [EVALUATION_FILE], finished=False)
        logger.info("%s", psi_check(gvf_evaluation["models"][0]["per_gamma"]))
    with _stage("train-policy", durations):
        policy = policy_stage(out / "policy", out / "gvf", out / "dataset", profile, seed, dataset)
    with _stage("report", durations):
        run_config = json.loads((out / "policy" / "config.json").read_text())["config"]  # checked with the run
        plot_success_curves({"training": out / "policy"}, report / "success_rate.png", run_title(run_config))
        rollout_success = _record_rollout(out, report / "rollout.gif", seed)
    summary = {
        "profile": profile_name,
        "seed": seed,
        "sizes": dataclasses.asdict(profile),
        "dataset": {
            "episodes": dataset.num_episodes,
            "transitions": dataset.num_transitions,
            "successes": int(dataset.terminated.sum()),
        },
        "gvf_evaluation": gvf_evaluation["models"][0]["per_gamma"],
        "policy": policy,
        "recorded_rollout_success": rollout_success,
        "stage_seconds": durations,
    }
    write_json(report / "summary.json", summary)
    report_files = [f"report/{path.name}" for path in sorted(report.iterdir()) if path.is_file()]
    write_manifest(out, "pipeline", report_files, finished=True)
    return summary
