"""``cfpred experiment protocol``: the paper's real-world protocol, end to end, on the simulated workcell.

Stages, each skipped when done and resumed when interrupted (``OUT/...``), in the order a user of a real
arm takes them:

1. ``target.json``: the taught target (the workcell hand-guides the arm to it);
2. ``dataset``: the profile's offline PBVS and random runs through the real robot's env
   (``cfpred robot collect``): the slot where the target was taught (the paper trains with it fixed),
   kinematic success labels, the safety monitor, the online stage's torque noise and bias, no simulator
   state; optionally at drawn grasps (``drawn_grasps``) or with the slot moved before each run
   (``offline_slot_shift``), and then optionally ``pair_dataset``, the same runs at the taught grasp and slot
   for the classifier pair alone (``pair_runs``);
3. ``gvf``: the GVFs on it;
4. ``classifiers``: two success classifiers (``cfpred train-success-classifier``; on ``pair_dataset`` when
   there is one) and their held-out error rates; with ``label_rounds``, rounds of operator labels at drawn
   grasps (``grasp_labels/round_R``, :mod:`cfpred.experiments.grasp_labels`), each followed by the pair
   trained again on them (``classifiers_labelled_R``), the last of which the online stage reads;
5. ``policy``: online RL on the real robot's env (``train-policy --robot simulated``): success from the
   classifier pair, the grasp nominal until the last 100 episodes reach 84 % and then drawn per episode,
   torque noise and bias on F_t, the safety monitor;
6. the Fig. 7 scenarios on that policy (``cfpred evaluate-scenarios``).

It ends with one table (``OUT/protocol.json``): robot hours to 84 % beside the paper's 6.8, the final rate
(as the classifier pair called it, and by the simulator's ground truth), the classifier pair's error rates,
the scenarios' rates, and the paper's timeline (the offline stages' robot and compute hours, kept in
``OUT/timeline.json`` across interruptions by :class:`~cfpred.experiments.timeline.StageTimes`, and the
online stage's) (:mod:`cfpred.experiments.protocol_report` prints it). With ``results``, the run's
small files are copied there (:data:`ARCHIVED_FILES`), and ``cfpred experiment protocol-report`` sets the
archived runs side by side.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any, Literal

from cfpred.experiments.grasp_labels import LABEL_EPISODES
from cfpred.experiments.pipeline import PipelineProfile, dataset_stage, gvf_stage, profile_policy_config
from cfpred.experiments.timeline import StageTimes
from cfpred.files import atomic_path, directory_lock, write_json
from cfpred.representations.config import RepresentationTrainConfig
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.run_dir import (
    EPISODES_FILE,
    KEPT_POLICIES,
    SUCCESS_WINDOW,
    EpisodeRow,
    KeptPolicy,
    kept_policy_step,
    read_episodes,
)
from cfpred.robot.cells import check_slot_shift
from cfpred.robot.safety import DEFAULT_TORQUE_THRESHOLDS
from cfpred.robot.success import LABEL_DEPTH, recorded_label_depth
from cfpred.sim.scene import SceneConfig
from cfpred.task import SUCCESS_DEPTH

GRASP_SCHEDULE = 0.84
"""The success rate at which the paper starts to randomise the grasp (Sec. V-B: "when the success rate
reached 84% after 6.8 hrs of training")."""
PAPER_ROBOT_HOURS_TO_84 = 6.8
"""The paper's robot time to that rate (the same sentence)."""
PAPER_COLLECTION_HOURS = 0.5
"""The paper's robot time of the offline data, teaching included (Sec. V-B, "Offline training": "40K offline
samples by 400 runs which took 0.5 hr including the human teaching time")."""
PAPER_OFFLINE_HOURS, PAPER_ONLINE_HOURS = 4.5, 8.7
"""The paper's offline and online training time (Sec. V-B: "about 13.2 hrs which contains 4.5 hrs offline and
8.7 hrs online training")."""
TORQUE_NOISE_STD = 0.3
"""Nm of white noise on F_t: cfpred's guess at a Franka's tau_ext_hat_filtered at rest (the paper gives none)."""
TORQUE_BIAS = 0.5
"""Nm of constant bias on F_t: the same kind of guess (the estimate's model error in free motion)."""
TORQUE_THRESHOLDS = tuple(2.5 * threshold for threshold in DEFAULT_TORQUE_THRESHOLDS)
"""The safety monitor's stop thresholds on the workcell (Nm): 2.5 times libfranka's example values, where PBVS
keeps all but one of the insertions that 3 times allows (`cfpred robot safety-study`, docs/real_robot.md).
At the example values the no-noise protocol reached 0.46 and 0.50 in 100k steps, most episodes ending in a
joint-2 torque stop; at these, 0.82 by 50k (results/protocol). The paper gives none."""
SUCCESS_FRAMES = 5
"""Frames in a row on which the classifier pair must agree before a training episode ends in success (5
control periods at 30 Hz). The pair, trained on the taught grasp, calls pegs still 11 to 20 mm short once
the grasp changes; with one frame the 84 % that changes the grasp was 0.59 to 0.72 insertions, with 5 it was
0.84 to 0.85 on 4 of 4 online seeds, and the last 100 episodes inserted 0.53 to 0.67 against 0.33 to 0.39
(results/protocol, docs/real_robot.md). The paper counts one frame."""
OUTCOME_STEPS = 20_000
"""Online steps per row of a protocol run's training outcomes (``protocol-report``), and per which its calls
without an insertion are counted."""
CLASSIFIER_STEPS = 5_000
"""Training steps of each success classifier."""
PairRuns = Literal["shared", "taught"]
PAIR_RUNS: tuple[PairRuns, ...] = ("shared", "taught")
"""The classifier pair's offline runs (:attr:`ProtocolJob.pair_runs`)."""
PAIR_DATASET = "pair_dataset"
"""The directory (in ``OUT``) of the pair's own runs at the taught grasp and slot, with ``pair_runs='taught'``."""
FIGURES_NAME = "protocol.json"
ARCHIVED_FILES = (
    "target.json",
    "classifiers/pair.json",
    "policy/config.json",
    f"policy/{EPISODES_FILE}",
    "policy/eval.csv",
    "policy/summary.json",
    FIGURES_NAME,
)
"""A finished protocol's small files (relative to its directory) that ``results`` keeps, its figures last so
that an archive holding them is whole."""


@dataclasses.dataclass(frozen=True)
class ProtocolJob:
    """One run of the protocol.

    Attributes:
        out: Its directory.
        profile: The pipeline profile whose sizes it takes (its slot is fixed here whatever it says).
        seed: Seed of every stage (of the offline ones only, with ``policy_seed``).
        policy_seed: Seed of the online stage when not ``seed``: another online run on the same offline
            stages (copy them and ``timeline.json`` into ``out`` first), to tell an online seed's luck from
            the setting's effect.
        policy_steps: Online steps (the profile's when None).
        classifier_steps: Training steps of each success classifier.
        trials: Trials per Fig. 7 scenario.
        torque_noise_std: Nm of white noise on the joint torques F_t (0: none).
        torque_bias: Nm of constant bias on F_t (0: none).
        torque_thresholds: The safety monitor's stop thresholds (Nm, 7), offline and online.
        success_frames: Frames in a row on which the classifier pair must agree before an episode ends in
            success (online).
        slot_shift: Radius (m) of each online training episode's random slot displacement
            (:attr:`~cfpred.rl.config.PolicyTrainConfig.slot_shift`); 0, the paper's, holds it fixed.
        label_rounds: Rounds of operator labels at drawn grasps before the online stage, the pair trained
            again after each (:mod:`cfpred.experiments.grasp_labels`); 0, the paper's, trains the pair on the
            kinematic labels of the taught grasp only.
        label_episodes: Episodes of each labelling round.
        label_fraction: Each classifier minibatch's share of the rounds' labels when they train the pair again.
        label_depth: Depth beyond the taught target (m) at which the offline runs' kinematic labels, and so
            the classifier pair trained on them, call success (:data:`~cfpred.robot.success.LABEL_DEPTH`);
            ``SUCCESS_DEPTH``, the task's own, leaves the pair no margin for the pegs it misjudges at grasps
            its images never showed.
        drawn_grasps: Whether each offline run re-grasps the peg at a grasp drawn from the online stage's
            ranges, its target and labels following the grasp (``collect_on_robot``'s ``drawn_grasps``), so
            that the GVF, the classifier pair and the prior data have seen the grasps of the schedule's second
            phase; False, the paper's, collects at the taught grasp.
        offline_slot_shift: Radius (m) of each offline run's random slot displacement, the target moved with
            the slot (``collect_on_robot``'s ``slot_shift``), so that psi must find the slot in the image while
            the GVF still reads the joints; 0, the paper's, collects at the taught slot. The online stage's
            slot stays fixed (``slot_shift``).
        gvf_reads_joints: Whether the GVF reads the joint angles (:attr:`~cfpred.gvf.config.GVFTrainConfig.read_joints`;
            True, the paper's); without them psi must find the slot in the image, which a policy trained at a
            fixed slot needs to follow a moved one.
        gripper_grasps: Whether the online stage's grasp changes are grasps: the workcell feeds the peg at the
            drawn grasp between the open fingers of its :class:`~cfpred.robot.workcell.SimulatedGripper`,
            which hold it where they close (``PolicyTrainConfig.grasp_width``, the scene's peg width); False
            places the peg at the drawn grasp.
        pair_runs: Which offline runs train the classifier pair: ``shared``, the paper's, the GVF's own;
            ``taught``, a second collection of the profile's runs at the taught grasp and slot
            (``OUT/pair_dataset``, one more offline stage of robot time), for runs at drawn grasps or moved
            slots (``drawn_grasps``, ``offline_slot_shift``): where the grasp varies, the image does not tell
            the peg's depth to the millimetre, at the taught grasp it does, while psi and the prior data keep
            the grasps and slots the policy will meet.
        target_entropy: The policy's entropy target (``PolicyTrainConfig.target_entropy``; None, the
            default, is -dim(actions)): lower, the training episodes' actions are less noisy.
        stop_penalty: A safety stop or reflex in the online stage and the prior data as a failure with this
            penalty (``PolicyTrainConfig.stop_penalty``); None, the default, keeps a stop a truncation.
        review_below: The online stage puts the pair's calls whose confidence is below this to the operator
            (``PolicyTrainConfig.review_success`` with ``review_below``; on the simulated workcell the
            simulator's ground truth answers), an overruled call a failure; None, the paper's, reviews none.
        kept_policy: Which of the online stage's policies the Fig. 7 trials test
            (:data:`~cfpred.rl.run_dir.KeptPolicy`): ``final``, the paper's, or ``best-evaluated``; on a finished
            ``out`` another choice tests the other policy without training again.
        results: Where the finished run's small files are copied (:data:`ARCHIVED_FILES`; e.g.
            results/protocol/NAME, for protocol-report); None: nowhere.
    """

    out: Path
    profile: PipelineProfile
    seed: int = 0
    policy_seed: int | None = None
    policy_steps: int | None = None
    classifier_steps: int = CLASSIFIER_STEPS
    trials: int = 20
    torque_noise_std: float = TORQUE_NOISE_STD
    torque_bias: float = TORQUE_BIAS
    torque_thresholds: tuple[float, ...] = TORQUE_THRESHOLDS
    success_frames: int = SUCCESS_FRAMES
    slot_shift: float = 0.0
    label_rounds: int = 0
    label_episodes: int = LABEL_EPISODES
    label_fraction: float = RepresentationTrainConfig.label_fraction
    label_depth: float = LABEL_DEPTH
    drawn_grasps: bool = False
    offline_slot_shift: float = 0.0
    gvf_reads_joints: bool = True
    gripper_grasps: bool = False
    pair_runs: PairRuns = "shared"
    target_entropy: float | None = PolicyTrainConfig.target_entropy
    stop_penalty: float | None = PolicyTrainConfig.stop_penalty
    review_below: float | None = None
    kept_policy: KeptPolicy = "final"
    results: Path | None = None

    def __post_init__(self) -> None:
        check_slot_shift(self.slot_shift)
        check_slot_shift(self.offline_slot_shift, "offline_slot_shift")  # refused before any stage runs
        if self.kept_policy not in KEPT_POLICIES:
            raise ValueError(f"kept_policy must be one of {', '.join(KEPT_POLICIES)}, got {self.kept_policy!r}")
        if self.pair_runs not in PAIR_RUNS:
            raise ValueError(f"pair_runs must be one of {', '.join(PAIR_RUNS)}, got {self.pair_runs!r}")
        if self.pair_runs == "taught" and not (self.drawn_grasps or self.offline_slot_shift):
            raise ValueError(
                "pair_runs='taught' collects the pair's runs apart from offline runs at drawn grasps or moved "
                "slots; the offline runs here are already at the taught grasp and slot"
            )
        if self.label_rounds < 0 or self.label_episodes < 1:
            raise ValueError(
                f"label_rounds must be >= 0 and label_episodes >= 1, got {self.label_rounds} and {self.label_episodes}"
            )
        if not SUCCESS_DEPTH <= self.label_depth < SceneConfig.hole_depth:
            raise ValueError(
                f"label_depth must be in [SUCCESS_DEPTH = {SUCCESS_DEPTH}, the hole's depth "
                f"{SceneConfig.hole_depth}) m, got {self.label_depth!r}"
            )


def _grasps_name(drawn: bool) -> str:
    """How a protocol's offline runs held the peg, in words."""
    return "drawn grasps" if drawn else "the taught grasp"


def grasp_switch_index(episodes: list[EpisodeRow]) -> int | None:
    """The index of the first training episode at a changed grasp; None when the grasp never changed or the
    run logs no ground truth (``inserted``)."""
    switch = next((i for i, e in enumerate(episodes) if e.grasp_randomized), None)
    return None if switch is None or episodes[0].inserted is None else switch


def inserted_before_switch(policy_run: Path) -> float | None:
    """The simulator's insertion rate over the 100 training episodes of ``policy_run`` before the grasp began to
    change (what the pair's 84 % was in truth); None when it never changed or the run has no ground truth."""
    episodes = read_episodes(policy_run)
    switch = grasp_switch_index(episodes)
    if switch is None:
        return None
    window = episodes[max(0, switch - SUCCESS_WINDOW) : switch]
    return sum(bool(e.inserted) for e in window) / len(window)


def after_switch(policy_run: Path) -> dict[str, float] | None:
    """The training episodes of ``policy_run`` from the grasp switch on, by the simulator's ground truth: the
    pair's calls of success without an insertion per :data:`OUTCOME_STEPS` online steps
    (``false_calls_per_20k``: the reward the policy can game), and the insertion rate (``inserted_rate``);
    None when the grasp never changed or the run has no ground truth."""
    episodes = read_episodes(policy_run)
    switch = grasp_switch_index(episodes)
    if switch is None:
        return None
    after = episodes[switch:]
    steps = after[-1].step - (episodes[switch - 1].step if switch else 0)
    false_calls = sum(e.success and not e.inserted for e in after)
    return {
        "false_calls_per_20k": round(false_calls * OUTCOME_STEPS / steps, 1),
        "inserted_rate": round(sum(bool(e.inserted) for e in after) / len(after), 3),
    }


def operator_review(policy_run: Path, review_below: float) -> dict[str, Any]:
    """The operator's answers to the pair's doubtful calls in a run trained with ``review_below``: how many
    calls were put (``answers``), how many of those were overruled, and the answers per robot hour of the
    run (the labelling effort)."""
    episodes = read_episodes(policy_run)
    answers = [e.review for e in episodes if e.review in ("confirmed", "overruled")]
    hours = (episodes[-1].robot_seconds or 0.0) / 3600 if episodes else 0.0
    return {
        "review_below": review_below,
        "answers": len(answers),
        "overruled": answers.count("overruled"),
        "answers_per_robot_hour": round(len(answers) / hours, 1) if hours else None,
    }


def run_protocol(job: ProtocolJob) -> dict[str, Any]:
    """Runs (or resumes) every stage and returns the protocol's figures (also in ``OUT/protocol.json``).

    Raises:
        DatasetError, GVFModelError, ValueError: a stage's input is damaged or of another configuration.
        DirectoryLockedError: another process is running the protocol into ``OUT``.
    """
    with directory_lock(job.out):
        figures = _run_stages(job)
        if job.results is not None:
            archive_protocol(Path(job.out), Path(job.results))
        return figures


def archive_protocol(out: Path, results: Path) -> None:
    """Copies the small files of the finished protocol in ``out`` to ``results`` (:data:`ARCHIVED_FILES`)."""
    for name in ARCHIVED_FILES:
        (results / name).parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(results / name) as staged:
            shutil.copyfile(out / name, staged)


def _check_collection(
    path: Path, dataset: Any, job: ProtocolJob, noise: Any, safety: Any, drawn_grasps: bool, slot_shift: float
) -> None:
    """Refuses the dataset at ``path`` unless it was collected on the workcell as ``job`` collects: the online
    stage's torque noise and stop, the label depth, and the grasps and slot displacement asked for.

    Raises:
        DatasetError: it was collected otherwise (the message names the setting and how to proceed).
    """
    from cfpred.data import DatasetError
    from cfpred.data.collection import drawn_grasps_of, slot_shift_of
    from cfpred.data.dataset import ROBOT_KEY
    from cfpred.task import PEG_IN_HOLE_REAL_ID

    if dataset.metadata.get("cfpred_env_id") != PEG_IN_HOLE_REAL_ID:
        raise DatasetError(
            f"{path} was collected with the simulator's env (an older protocol's): remove it to collect it on the "
            "workcell"
        )
    collected_on = json.loads(dataset.metadata.get(ROBOT_KEY, "{}"))
    wanted_noise = json.loads(json.dumps(dataclasses.asdict(noise))) if noise.enabled else None
    checks = (  # (what, as collected, as asked, what to do)
        ("torque noise", collected_on.get("torque_noise"), wanted_noise, "remove it to collect it again"),
        (
            "the torque stop (Nm)",
            collected_on.get("safety", {}).get("torque_thresholds"),
            list(safety.torque_thresholds),
            "pass --torque-thresholds as collected, or remove it",
        ),
        (
            "success labels at (m)",
            recorded_label_depth(collected_on),
            job.label_depth,
            "pass --label-depth as collected, or remove it",
        ),
        (
            "the grasps",
            _grasps_name(drawn_grasps_of(collected_on)),
            _grasps_name(drawn_grasps),
            "pass --drawn-grasps/--taught-grasps as collected, or remove it",
        ),
        (
            "the slot's displacement radius (m)",
            slot_shift_of(collected_on),
            slot_shift,
            "pass --offline-slot-shift as collected, or remove it",
        ),
    )
    for what, collected, asked, remedy in checks:
        if collected != asked:
            raise DatasetError(
                f"{path} was collected with {what} {collected}, this protocol asks for {asked}: {remedy}"
            )


def _run_stages(job: ProtocolJob) -> dict[str, Any]:
    """:func:`run_protocol`'s stages, under its lock."""
    from cfpred.data import CollectionConfig
    from cfpred.data.collection import collect_on_robot
    from cfpred.experiments.scenarios import evaluate_scenarios
    from cfpred.manifest import read_manifest
    from cfpred.representations.success_classifiers import FIGURES_FILE, train_success_classifiers
    from cfpred.rl.run_dir import finished_summary, read_run_config
    from cfpred.rl.train import train_policy
    from cfpred.robot.safety import SafetyLimits
    from cfpred.robot.simulated import TorqueNoise
    from cfpred.robot.target import TaughtTarget
    from cfpred.robot.workcell import SimulatedWorkcell

    fixed_slot = dataclasses.replace(job.profile.collection, randomize_slot=False)
    gvf = dataclasses.replace(job.profile.gvf, read_joints=job.gvf_reads_joints)
    out, profile = Path(job.out), dataclasses.replace(job.profile, collection=fixed_slot, gvf=gvf)
    out.mkdir(parents=True, exist_ok=True)
    times = StageTimes(out)
    target = out / "target.json"
    if not target.is_file():
        workcell = SimulatedWorkcell(seed=job.seed)
        workcell.teach().save(target)
        times.add("robot_seconds", "teach", workcell.driver.elapsed)
        workcell.close()
    safety = SafetyLimits.with_torque_thresholds(job.torque_thresholds)

    # The offline runs read the same torque estimate as the online ones, as on a real arm: prior data
    # without the noise and bias gave states that no online state resembles (docs/real_robot.md).
    noise = TorqueNoise(job.torque_noise_std, (job.torque_bias,))

    def offline_stage(name: str, drawn_grasps: bool, slot_shift: float, stage: str) -> Any:
        """``OUT/name``, collected on the workcell first if missing (its robot time under ``stage``), checked."""

        def collect_on_the_workcell(path: Path, config: CollectionConfig) -> None:
            workcell = SimulatedWorkcell(torque_noise=noise, seed=job.seed)
            try:
                collect_on_robot(
                    path,
                    config,
                    workcell,
                    TaughtTarget.load(target),
                    safety,
                    label_depth=job.label_depth,
                    drawn_grasps=drawn_grasps,
                    slot_shift=slot_shift,
                )
            finally:
                times.add("robot_seconds", stage, workcell.driver.elapsed)  # this call's episodes
                workcell.close()

        collected = dataset_stage(out, profile, job.seed, collect_with=collect_on_the_workcell, name=name)
        _check_collection(out / name, collected, job, noise, safety, drawn_grasps, slot_shift)
        return collected

    dataset = offline_stage("dataset", job.drawn_grasps, job.offline_slot_shift, "collection")
    pair_name = PAIR_DATASET if job.pair_runs == "taught" else "dataset"
    pair_dataset = dataset if pair_name == "dataset" else offline_stage(pair_name, False, 0.0, "pair_collection")
    gvf_manifest = read_manifest(out / "gvf") if (out / "gvf").is_dir() else None
    with times.compute("gvf", done=gvf_manifest is not None and gvf_manifest["finished"]):
        gvf_stage(out, dataset, profile, job.seed)
    classifiers = out / "classifiers"
    if (classifiers / FIGURES_FILE).is_file():
        classifier_figures = json.loads((classifiers / FIGURES_FILE).read_text())
    else:
        with times.compute("classifiers", done=False):
            classifier_figures = train_success_classifiers(
                pair_dataset, classifiers, job.classifier_steps, (job.seed, job.seed + 1), str(out / pair_name)
            )
    rounds, classifiers = _label_stage(job, out, pair_name, pair_dataset, classifiers, noise, safety, times)
    if rounds:  # the figures of the pair the online stage reads, the last one trained on the labels
        classifier_figures = json.loads((classifiers / FIGURES_FILE).read_text())
    policy = out / "policy"
    config = profile_policy_config(
        profile,
        out / "gvf",
        out / "dataset",
        job.seed if job.policy_seed is None else job.policy_seed,
        env_kwargs={},
        robot="simulated",
        target=str(target),
        success_classifiers=str(classifiers),
        torque_noise_std=job.torque_noise_std,
        torque_bias=job.torque_bias,
        torque_thresholds=job.torque_thresholds,
        success_frames=job.success_frames,
        slot_shift=job.slot_shift,
        grasp_schedule=GRASP_SCHEDULE,
        grasp_width=SceneConfig().peg_width if job.gripper_grasps else None,
        target_entropy=job.target_entropy,
        stop_penalty=job.stop_penalty,
        review_success=job.review_below is not None,
        review_below=job.review_below,
        **({} if job.policy_steps is None else {"steps": job.policy_steps}),
    )
    summary = finished_summary(policy)
    if summary is None or summary["steps"] != config.steps:  # unfinished, or asked to go on (--steps)
        summary = train_policy(config, policy, resume=policy.is_dir() and read_manifest(policy) is not None)
    scenarios = evaluate_scenarios(policy, job.trials, job.seed, kept=job.kept_policy)
    figures = {
        "robot_hours_to_84": summary["robot_hours_to_84"],
        "robot_hours": summary["robot_hours"],
        "grasp_switch_step": summary["grasp_switch_step"],
        "final_success_rate_100": summary["final_success_rate_100"],
        "final_inserted_rate_100": summary.get("final_inserted_rate_100"),
        "inserted_before_switch": inserted_before_switch(policy),
        "after_switch": after_switch(policy),
        "steps": summary["steps"],
        **({"continued_at": list(continued)} if (continued := read_run_config(policy).continued_at) else {}),
        "policy_seed": job.seed if job.policy_seed is None else job.policy_seed,
        "torque_noise_std": job.torque_noise_std,
        "torque_bias": job.torque_bias,
        "torque_thresholds": list(safety.torque_thresholds),
        "success_frames": job.success_frames,
        "slot_shift": job.slot_shift,
        "label_depth": job.label_depth,
        **({"drawn_grasps": True} if job.drawn_grasps else {}),
        **({"offline_slot_shift": job.offline_slot_shift} if job.offline_slot_shift else {}),
        **({} if job.gvf_reads_joints else {"gvf_reads_joints": False}),
        **({"gripper_grasps": True} if job.gripper_grasps else {}),
        **({"pair_runs": job.pair_runs} if job.pair_runs != "shared" else {}),
        **({"target_entropy": job.target_entropy} if job.target_entropy is not None else {}),
        **({"stop_penalty": job.stop_penalty} if job.stop_penalty is not None else {}),
        **({"review": operator_review(policy, job.review_below)} if job.review_below is not None else {}),
        "classifiers": classifier_figures,
        **({"label_rounds": [dataclasses.asdict(r) for r in rounds]} if rounds else {}),
        **(
            {"kept_policy": job.kept_policy, "kept_policy_step": kept_policy_step(policy, job.kept_policy)}
            if job.kept_policy != "final"
            else {}
        ),
        "scenarios": scenarios,
        "timeline": {
            "robot_hours": times.hours("robot_seconds"),
            "compute_hours": times.hours("compute_seconds"),
            "online_wall_hours": round(summary["wall_seconds"] / 3600, 3),
        },
    }
    write_json(out / FIGURES_NAME, figures)
    return figures


def _label_stage(
    job: ProtocolJob,
    out: Path,
    pair_name: str,
    dataset: Any,
    classifiers: Path,
    noise: Any,
    safety: Any,
    times: StageTimes,
) -> tuple[list[Any], Path]:
    """The labelling rounds (``job.label_rounds``, each resumed or skipped when done) and the pair each one's
    labels train beside the pair's offline runs ``dataset`` (``OUT/pair_name``; its compute time in ``times``;
    the rounds keep their robot time); returns the rounds' figures and the pair the online stage reads
    (``classifiers`` itself without rounds)."""
    from cfpred.experiments.grasp_labels import label_round
    from cfpred.representations.success_classifiers import (
        CLASSIFIER_DIRS,
        FIGURES_FILE,
        ClassifierPair,
        train_success_classifiers,
    )
    from cfpred.robot.labels import load_labels
    from cfpred.robot.target import TaughtTarget
    from cfpred.robot.workcell import SimulatedWorkcell

    rounds, rounds_dir = [], out / "grasp_labels"
    target = TaughtTarget.load(out / "target.json")
    for index in range(job.label_rounds):
        workcell = SimulatedWorkcell(torque_noise=noise, seed=job.seed)
        try:
            pair = ClassifierPair(classifiers / CLASSIFIER_DIRS[0], classifiers / CLASSIFIER_DIRS[1])
            round_dir = rounds_dir / f"round_{index}"
            rounds.append(
                label_round(
                    workcell,
                    target,
                    pair,
                    round_dir,
                    index,
                    job.label_episodes,
                    job.seed,
                    safety,
                    job.success_frames,
                    detector_id=pair.identity,
                )
            )
        finally:
            workcell.close()
        classifiers = out / f"classifiers_labelled_{index + 1}"
        labelled = [rounds_dir / f"round_{k}" for k in range(index + 1) if rounds[k].calls]
        labels = load_labels(labelled, dataset.observations["image"].shape[1]) if labelled else None
        with times.compute("classifiers_labelled", done=(classifiers / FIGURES_FILE).is_file()):
            train_success_classifiers(  # a pair already trained on these labels and settings is not trained again
                dataset,
                classifiers,
                job.classifier_steps,
                (job.seed, job.seed + 1),
                str(out / pair_name),
                operator_labels=labels,
                label_fraction=job.label_fraction,
            )
    return rounds, classifiers
