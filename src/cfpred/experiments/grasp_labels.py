"""Labels for grasps the success pair never saw: rounds of PBVS episodes at drawn grasps, the operator asked
whenever the pair calls a success, the pair trained again on the answers.

The pair learns from the offline runs' kinematic labels, which hold only at the taught grasp
(:mod:`cfpred.robot.success`). Once the protocol's schedule changes the grasp, a peg held further up the
fingers stops short of the hole's 20 mm while its image looks inserted, and the pair calls it (docs/
real_robot.md: 42-76 such calls per 20k steps, a median 17-19 mm deep). HIL-SERL's answer is labels from the
operator on the situations the classifier will meet; here the grasps the schedule will draw are known
before the online stage, so a labelling round plays PBVS towards the taught target at such grasps (which
leaves pegs short of, at and past the success depth: the hard cases), puts each call of the pair to the
operator with the arm held (the env's ``success_review``, as ``train-policy --review-success`` does), and
keeps every answer with the image the pair judged (:mod:`cfpred.robot.labels`). The next round's pair is
trained on the dataset and every label so far; its calls on the next round's fresh grasps are its held-out
test. On the simulated workcell the operator is the simulator's ground truth, which also says how many
insertions the pair missed.

Layout: ``OUT/round_R/operator_labels/episode_NNNNNN.npz`` (the answers) and ``OUT/round_R/round.json`` (the
round's figures and what it was played with, written last: a round without it is played again, its labels
rewritten under the same names; one played with another pair or settings is refused).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from cfpred.controllers import make_controller
from cfpred.controllers.settings import ControllerSettings
from cfpred.episodes import run_episode
from cfpred.files import write_json
from cfpred.robot.cells import RobotCell
from cfpred.robot.labels import record_label
from cfpred.robot.safety import SafetyLimits
from cfpred.robot.success import SuccessDetector
from cfpred.robot.target import TaughtTarget
from cfpred.seeding import stream_seed

LABEL_EPISODES = 100
"""PBVS episodes (each at its own drawn grasp) of a labelling round."""
ROUND_FILE = "round.json"
"""A finished round's figures, inside its directory."""
LABEL_GRASPS, LABEL_RESETS = "label-grasps", "label-resets"
"""The rounds' random streams (:mod:`cfpred.seeding`): each episode's grasp and its reset."""


@dataclasses.dataclass(frozen=True)
class LabelRound:
    """What one round asked and found.

    Attributes:
        index: The round's number, from 0.
        episodes: PBVS episodes played, each at its own drawn grasp.
        calls: Successes the pair called (each put to the operator: the round's labels).
        overruled: Calls the operator overruled: the pair's false positives on grasps it had not been
            trained on (rounds after the first) or never saw (the first).
        missed: Episodes that ended with the peg inserted but no call (the simulator's ground truth; None on a
            cell that cannot tell).
        robot_seconds: Robot time the round took.
    """

    index: int
    episodes: int
    calls: int
    overruled: int
    missed: int | None
    robot_seconds: float

    @property
    def confirmed(self) -> int:
        """Calls the operator confirmed."""
        return self.calls - self.overruled


def label_round(
    cell: RobotCell,
    target: TaughtTarget,
    detector: SuccessDetector,
    out: Path,
    index: int,
    episodes: int = LABEL_EPISODES,
    seed: int = 0,
    safety: SafetyLimits = SafetyLimits(),
    success_frames: int = 1,
    progress: bool = True,
    detector_id: str = "",
) -> LabelRound:
    """Plays (or returns the finished) round ``index`` into ``out``: ``episodes`` PBVS episodes on ``cell``,
    each at a grasp drawn from the full ranges, ``detector`` asked for ``success_frames`` frames in a row as
    online, and its every call put to the cell's reviewer. The grasp is put back to the taught one after;
    ``progress`` shows a bar of the episodes. ``detector_id`` names the detector (a pair's weight digests):
    a finished round is returned only if it was played with the same detector, episodes, seed and frames.

    Raises:
        ValueError: ``episodes`` < 1, or ``out`` holds a round played otherwise.
    """
    import gymnasium as gym
    from tqdm import tqdm

    from cfpred.envs.peg_in_hole_real import PegInHoleRealEnv
    from cfpred.task import IMAGE_SIZE, MAX_EPISODE_STEPS

    if episodes < 1:
        raise ValueError(f"a labelling round needs at least one episode, got {episodes}")
    out = Path(out)
    played_with = {"episodes": episodes, "seed": seed, "success_frames": success_frames, "detector": detector_id}
    if (out / ROUND_FILE).is_file():
        finished = json.loads((out / ROUND_FILE).read_text())
        if finished.get("played_with") != played_with:
            raise ValueError(
                f"{out} holds a round played with {finished.get('played_with')}, not {played_with}: remove it to "
                "play it again"
            )
        return LabelRound(**{field.name: finished[field.name] for field in dataclasses.fields(LabelRound)})
    env = gym.wrappers.TimeLimit(  # an episode the pair never calls ends where a training episode would
        PegInHoleRealEnv(
            cell.driver,
            cell.camera,
            target,
            detector,
            image_size=detector.image_size or IMAGE_SIZE,  # the size the pair reads
            safety=safety,
            success_frames=success_frames,
            success_review=cell.review_success,
        ),
        MAX_EPISODE_STEPS,
    )
    ground_truth = getattr(cell, "is_success", None)  # the simulated workcell's; a real arm has none
    started = cell.driver.elapsed
    calls = overruled = missed = 0
    for episode in tqdm(range(episodes), desc=f"label round {index}", unit="episode", disable=not progress):
        cell.regrasp(np.random.default_rng(stream_seed(seed, f"{LABEL_GRASPS}-{index}", episode)))
        episode_seed = stream_seed(seed, f"{LABEL_RESETS}-{index}", episode)
        controller = make_controller("pbvs", ControllerSettings(), seed=episode_seed)
        controller.reset(seed=episode_seed)
        policy = lambda observation, info, act=controller.act: act(observation, info)[0]
        info = run_episode(env, policy, episode_seed).info
        if info.get("review") is not None:  # the call ends the episode: its last step holds the answer
            calls += 1
            overruled += info["review"] == "overruled"
            record_label(out, episode, info["review_image"], info["review"] == "confirmed")
        elif ground_truth is not None and ground_truth():
            missed += 1
    cell.nominal_grasp()
    figures = LabelRound(
        index, episodes, calls, overruled, missed if ground_truth is not None else None, cell.driver.elapsed - started
    )
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / ROUND_FILE, {**dataclasses.asdict(figures), "played_with": played_with})
    return figures
