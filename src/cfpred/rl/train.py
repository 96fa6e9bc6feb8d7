"""``cfpred train-policy``: SAC, CrossQ or TQC (SBX, JAX) online; by default on [psi_t, F_t] with the
auxiliary reward, or on any state and reward of :mod:`cfpred.rl.states` and :mod:`cfpred.rl.rewards`.

Its run directory's files are :mod:`cfpred.rl.run_dir`'s.

The loop is cfpred's own (not SB3's ``learn``): each training episode ``i`` resets the env with its own seed
from the ``train-episodes`` stream, and checkpoints are taken only between episodes, with every random
state that decides the rest of the run (JAX keys, the warm-up action generator, NumPy's global generator
that SB3's replay buffer samples from). So a run resumed from a checkpoint is the same run, step for step,
as one that was never interrupted (``tests/rl/test_train.py``).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import logging
import os
import shutil
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cfpred.devices import DEFAULT_DEVICE, jax_device, use_jax_device
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.episodes import Step, deterministic, run_episode
from cfpred.files import directory_lock, sha256_of, write_bytes, write_json
from cfpred.gvf.learner import TrainingDivergedError
from cfpred.gvf.model import load as load_gvf
from cfpred.manifest import check_manifest, claim_output, read_manifest, write_manifest
from cfpred.rl.agents import actor_bytes, build_agent, explore, replay_buffer, set_actor, vector_size
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.learners import LocalLearner, RemoteLearner, Transition
from cfpred.rl.run_dir import (
    CONFIG_FILE,
    FINISHED_RUN_FILES,
    LOG_FILES,
    POLICY_FILE,
    SUCCESS_WINDOW,
    SUMMARY_FILE,
    VIDEOS_DIR,
    KeptPolicy,
    check_checkpoint,
    check_finished_run,
    check_resumable,
    comparable_config,
    complete_checkpoint,
    evaluated_policy_file,
    input_provenance,
    kept_policy,
    read_run_config,
    resumed_config,
    steps_to,
    write_logs,
)
from cfpred.robot.abort import AbortKey
from cfpred.robot.cells import slot_displacement
from cfpred.robot.labels import record_label
from cfpred.robot.success_key import SuccessKey
from cfpred.seeding import stream_rng, stream_seed
from cfpred.threads import claim_core, release_core, use_available_cores
from cfpred.video import write_video

logger = logging.getLogger(__name__)

if TYPE_CHECKING:
    import gymnasium as gym

    from cfpred.data import OfflineDataset
    from cfpred.rl.agents import Agent
    from cfpred.rl.ray_learner import RayLearner
    from cfpred.rl.vice import OnlineVice

TRAIN_EPISODES, EVAL_EPISODES, WARMUP_ACTIONS = "train-episodes", "eval-episodes", "warmup-actions"
GRASPS, SLOT_SHIFTS = "grasps", "slot-shifts"
"""The run's random streams (:mod:`cfpred.seeding`): training resets, evaluation resets, warm-up actions, and
the cell's re-grasps and slot displacements of a robot run."""
ROBOT_TIME_RATE = 0.84
"""The success rate whose robot time a robot run reports: the paper's 84 %, reached after 6.8 h on the robot."""


def _peg_in_hole(env: gym.Env) -> PegInHoleEnv:
    """The peg-in-hole env inside the online env's wrappers."""
    base = env.unwrapped
    if not isinstance(base, PegInHoleEnv):
        raise TypeError(f"the online env must wrap a PegInHoleEnv, it wraps {type(base).__name__}")
    return base


def evaluate_policy(agent: Agent, env: gym.Env, seed: int, episodes: int) -> dict[str, float]:
    """Deterministic episodes of ``agent`` on ``env``, episode ``i`` seeded from the evaluation stream."""
    played = [
        run_episode(env, deterministic(agent.policy), stream_seed(seed, EVAL_EPISODES, episode))
        for episode in range(episodes)
    ]
    return {
        "success_rate": float(np.mean([episode.success for episode in played])),
        "mean_return": float(np.mean([episode.episode_return for episode in played])),
    }


class PolicyTrainer:
    """Builds the env and the agent for a run directory and trains, checkpoints and resumes."""

    def __init__(self, config: PolicyTrainConfig, run_dir: Path, prior_dataset: OfflineDataset | None = None) -> None:
        from gymnasium import spaces

        from cfpred.rl.wrappers import make_online_env

        self.config = config
        self.run_dir = Path(run_dir)
        self.prior_dataset = prior_dataset  # config.prior_data's dataset when the caller has it loaded
        if config.learner_address is None:
            jax_device(config.device)  # refused before the arm moves, not in the child; a Ray host checks its own
        self.gvf = load_gvf(config.gvf_dir) if config.gvf_dir else None
        self.env = make_online_env(config, self.gvf)
        # One robot: a robot run evaluates on its training env (a simulator run on a twin, for its own seeds),
        # so its evaluations wait for the training episode to end (see _run_episode).
        self.eval_env = self.env if config.robot is not None else make_online_env(config, self.gvf)
        self._loop_counts: tuple[int, float, int] = (0, 0.0, 0)  # the Franka's periods, seconds, overruns so far
        space = self.env.action_space
        if not (isinstance(space, spaces.Box) and np.all(space.low == -1) and np.all(space.high == 1)):
            raise ValueError(f"the policy's action space must be Box(-1, 1), got {space}")
        self.run_config = {
            "config": dataclasses.asdict(config),
            **input_provenance(config),
            "observation_size": vector_size(self.env.observation_space),
        }
        check_buffer_fits(config.buffer_size, self.run_config["observation_size"], vector_size(space))
        self.affinity = os.sched_getaffinity(0)
        self.claimed_core: int | None = None  # a core this process holds a claim on (a learner on Ray)
        learner_core = self._claim_cores()
        learns_here = config.learner_address is None and learner_core is None
        use_jax_device(config.device if learns_here else DEFAULT_DEVICE)  # a parallel run acts on the CPU

        def acting_agent() -> Agent:
            return build_agent(config.algo, self.env, config.agent_kwargs())

        self.learner: LocalLearner | RemoteLearner | RayLearner
        if config.learner_address is not None:
            from cfpred.rl.ray_learner import RayLearner

            self.learner = RayLearner(acting_agent(), config)
        elif learner_core is not None:
            sizes = (self.run_config["observation_size"], vector_size(space))
            tensorboard = self.run_dir / "tensorboard" / "learner"
            self.learner = RemoteLearner(acting_agent, sizes, config, learner_core, tensorboard)
        else:
            self.learner = LocalLearner(acting_agent(), config)
        self.agent = self.learner.agent
        self.vice = self._attach_vice()
        if config.robot is None:
            base = _peg_in_hole(self.env)
            self._grasp_ranges = (base.grasp_offset_range, base.grasp_tilt_range)
        self.warmup_rng = stream_rng(config.seed, WARMUP_ACTIONS)
        self.steps = 0
        self.wall_seconds = 0.0
        self.episodes: list[dict[str, Any]] = []
        self.evaluations: list[dict[str, Any]] = []
        self.evaluated_actors: dict[int, bytes] = {}  # each evaluation's actor, by its step (checkpointed)

    def _attach_vice(self) -> OnlineVice | None:
        """VICE's classifier, attached to the training and the evaluation env's reward; None for a reward that
        is not learned online."""
        if not self.env.get_wrapper_attr("reward_provider").learns_online:
            return None
        from cfpred.rl.vice import OnlineVice, SuccessClassifier

        classifier = SuccessClassifier(vector_size(self.env.observation_space), self.config.seed)
        for env in (self.env, self.eval_env):
            env.get_wrapper_attr("reward_provider").attach(classifier)
        config = self.config
        return OnlineVice(classifier, config.success_reward, config.learning_starts, config.vice_interval)

    def _claim_cores(self) -> int | None:
        """With ``config.parallel``, pins this process (the actor) to its first core, with one torch and, if
        JAX has not started yet, one XLA thread, and returns the learner's core; None otherwise, and with a
        learner on Ray, which claims a core of its own (this process the first free one, so that a learner
        on this machine takes the next).

        Raises:
            ValueError: parallel training with fewer than two cores in this process's CPU affinity.
        """
        if not self.config.parallel:
            return None
        if self.config.learner_address is not None:  # the learner is Ray's: this process keeps one core
            self.claimed_core = claim_core()
            use_available_cores()
            return None
        cores = sorted(self.affinity)
        if len(cores) < 2:
            raise ValueError(f"parallel training needs two cores in this process's CPU affinity, it has {cores}")
        os.sched_setaffinity(0, {cores[0]})
        use_available_cores()
        return cores[1]

    # ------------------------------------------------------------------ persistence

    @property
    def checkpoint_dir(self) -> Path:
        """Where the resumable state lives."""
        return self.run_dir / "checkpoint"

    def save_checkpoint(self) -> None:
        """Learner, replay buffer, random states and logs, written whole before the old checkpoint goes.

        The new checkpoint is staged in ``checkpoint.tmp``; the old one is moved to ``checkpoint.old`` and
        deleted only once the new one is in place, so a kill at any moment leaves one complete checkpoint.
        """
        staging, old = self.run_dir / "checkpoint.tmp", self.run_dir / "checkpoint.old"
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        self.learner.save(staging)
        if self.vice is not None:
            self.vice.save(staging)
        (staging / "actor.msgpack").write_bytes(actor_bytes(self.agent))
        for step, actor in self.evaluated_actors.items():
            (staging / evaluated_policy_file(step)).write_bytes(actor)
        write_json(
            staging / "state.json",
            {
                "steps": self.steps,
                "wall_seconds": self.wall_seconds,
                "episodes": self.episodes,
                "evaluations": self.evaluations,
                "warmup_rng": self.warmup_rng.bit_generator.state,
            },
        )
        write_logs(staging, self.episodes, self.evaluations)
        write_manifest(staging, "checkpoint", [path.name for path in staging.iterdir()])
        if self.checkpoint_dir.exists():
            shutil.rmtree(old, ignore_errors=True)
            os.replace(self.checkpoint_dir, old)
        os.replace(staging, self.checkpoint_dir)
        write_logs(self.run_dir, self.episodes, self.evaluations)
        shutil.rmtree(old, ignore_errors=True)

    def _complete_checkpoint(self) -> Path | None:
        """The newest complete checkpoint directory (``checkpoint``, else a ``checkpoint.old`` left by a kill):
        one with its manifest, which is written last."""
        return complete_checkpoint(self.run_dir)

    def _start(self) -> None:
        """Creates the run directory with its ``config.json`` and an unfinished manifest in one step (staged in
        a sibling and renamed), so that a run directory always says what it is, even after a kill."""
        if read_manifest(self.run_dir) is not None:
            raise FileExistsError(f"{self.run_dir} already holds a run; pass --resume to continue it")
        if self.run_dir.is_dir() and any(self.run_dir.iterdir()):
            raise FileExistsError(
                f"{self.run_dir} holds files that are not a policy run: choose another --out (or empty it)"
            )
        staging = self.run_dir.with_name(f".{self.run_dir.name}.new")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        write_json(staging / CONFIG_FILE, self.run_config)
        write_manifest(staging, "run", [CONFIG_FILE], finished=False)
        os.replace(staging, self.run_dir)

    def try_resume(self) -> bool:
        """Continues from the newest complete checkpoint if there is one (to another ``steps`` if the config
        asks, :func:`~cfpred.rl.run_dir.resumed_config`); refuses one of another configuration, or a run whose
        files do not match its manifest."""
        manifest = check_manifest(self.run_dir, "run", finished=None)
        directory = self._complete_checkpoint()
        state = None if directory is None else check_checkpoint(directory)
        saved = json.loads((self.run_dir / CONFIG_FILE).read_text())
        checkpoint_steps = None if state is None else state["steps"]
        config = resumed_config(self.run_dir, saved, self.run_config, self.config, checkpoint_steps)
        self.config, self.run_config = config, {**self.run_config, "config": dataclasses.asdict(config)}
        saved_length = comparable_config(saved)["config"]
        if (config.steps, list(config.continued_at)) != (saved_length["steps"], saved_length["continued_at"]):
            self._lengthen()
        elif manifest["finished"]:  # its files are written again: say so first, so that a kill leaves no false digest
            write_manifest(self.run_dir, "run", [CONFIG_FILE], finished=False)
        if directory is None or state is None:
            return False
        self.learner.load(directory)
        if self.vice is not None:
            self.vice.load(directory)
        set_actor(self.agent, (directory / "actor.msgpack").read_bytes(), noise_key=True)
        self.steps, self.episodes, self.evaluations = state["steps"], state["episodes"], state["evaluations"]
        kept = [(row["step"], directory / evaluated_policy_file(row["step"])) for row in self.evaluations]
        self.evaluated_actors = {step: path.read_bytes() for step, path in kept if path.is_file()}
        if self.config.robot is not None and self.episodes:
            self._driver().elapsed = self.episodes[-1]["robot_seconds"]
        self.wall_seconds = state["wall_seconds"]
        self.warmup_rng.bit_generator.state = state["warmup_rng"]
        return True

    def _lengthen(self) -> None:
        """Rewrites ``config.json`` for the run's new ``steps`` or ``continued_at``, the manifest first saying
        the run is unfinished and lists no file, so that a kill at any moment leaves a run that resumes."""
        write_manifest(self.run_dir, "run", [], finished=False)
        write_json(self.run_dir / CONFIG_FILE, self.run_config)
        write_manifest(self.run_dir, "run", [CONFIG_FILE], finished=False)

    # ------------------------------------------------------------------ training

    def _prefill(self) -> None:
        """Puts the prior data's transitions into the replay buffer (``config.prior_data``), at a fresh start;
        their success states are VICE's examples of success."""
        if self.config.prior_data is None:
            return
        from cfpred.rl.prior import prior_transitions

        transitions = prior_transitions(Path(self.config.prior_data), self.env, self.config, self.prior_dataset)
        for transition in transitions:
            self.learner.add(transition)
        if self.vice is not None:
            next_states = np.array([t.next_observation for t in transitions])
            self.vice.set_success_examples(next_states[np.array([t.terminated for t in transitions], dtype=bool)])

    def _act(self, observation: np.ndarray) -> np.ndarray:
        """Uniform random actions before ``learning_starts``, then samples of the policy."""
        if self.steps < self.config.learning_starts:
            return self.warmup_rng.uniform(-1.0, 1.0, self.env.action_space.shape).astype(np.float32)
        action = explore(self.agent, observation)
        if not np.all(np.isfinite(action)):
            raise TrainingDivergedError(
                f"the policy's action at step {self.steps} is not finite ({action.tolist()}): the agent's networks "
                "diverged; the last checkpoint is as it was (lower the learning rate or change the seed)"
            )
        return action

    def _update(self) -> None:
        """Asks the learner for its update every ``train_freq`` env steps (it skips those of the warm-up)."""
        if self.steps % self.config.train_freq == 0:
            self.learner.update(self.steps)

    def _evaluate(self) -> None:
        """Plays the evaluation episodes (the operator's device, if any, not read: they measure the policy)."""
        intervenable = self.config.intervention is not None
        if intervenable:
            self.eval_env.set_wrapper_attr("accepting", False)
        try:
            played = evaluate_policy(self.agent, self.eval_env, self.config.seed, self.config.eval_episodes)
        finally:
            if intervenable:
                self.eval_env.set_wrapper_attr("accepting", True)
        evaluation = {"step": self.steps, **played}
        self.evaluations.append(evaluation)
        self.evaluated_actors[self.steps] = actor_bytes(self.agent)
        self.agent.logger.record("eval/success_rate", evaluation["success_rate"])

    def _control_loop(self) -> dict[str, Any]:
        """The Franka's control loop over the episode that just ended: its periods that ended late
        (``overruns``) and its rate (``loop_hz``: periods per second, from one command to the next)."""
        driver = self._driver()
        counts = (driver.periods, driver.period_seconds, driver.overruns)
        periods, seconds, overruns = (now - before for now, before in zip(counts, self._loop_counts, strict=True))
        self._loop_counts = counts
        return {"overruns": int(overruns), "loop_hz": round(periods / seconds, 2) if seconds > 0 else None}

    @property
    def grasp_randomized(self) -> bool:
        """Whether this episode's grasp is drawn from the env's ranges (``config.grasp_schedule``)."""
        schedule = self.config.grasp_schedule
        return schedule is None or steps_to(schedule, self.episodes) is not None

    def _driver(self) -> Any:
        """The driver of a robot run's cell (it counts the robot's time)."""
        return self.env.get_wrapper_attr("workcell").driver

    def _ground_truth(self) -> dict[str, Any]:
        """Whether the simulated workcell's peg is inserted now, by the simulator's ground truth (what the
        success detector, the classifier pair on a robot run, should have said at the episode's end), and
        how deep its tip is in the hole (mm)."""
        workcell = self.env.get_wrapper_attr("workcell")
        return {
            "inserted": bool(workcell.is_success()),
            "insertion_depth_mm": round(1000 * workcell.insertion_depth(), 1),
        }

    def _apply_grasp_schedule(self) -> None:
        """Sets the grasp of the coming episode: nominal until the schedule's success rate is first reached,
        drawn from the env's ranges after. A function of the episode log (and, on the robot's workcell, of
        the episode's index), so that a resumed run takes the same grasps."""
        if self.config.robot is not None:
            workcell = self.env.get_wrapper_attr("workcell")
            if self.grasp_randomized:
                workcell.regrasp(np.random.default_rng(stream_seed(self.config.seed, GRASPS, len(self.episodes))))
            else:
                workcell.nominal_grasp()
            return
        offset, tilt = self._grasp_ranges if self.grasp_randomized else ((0.0, 0.0), (0.0, 0.0))
        for env in (self.env, self.eval_env):
            base = _peg_in_hole(env)
            base.grasp_offset_range = offset
            base.grasp_tilt_range = tilt

    def _slot_shift(self) -> np.ndarray:
        """The coming training episode's slot displacement (x, y, 0; m): drawn uniformly over the disc of radius
        ``config.slot_shift`` from the episode's own stream, so that a resumed run moves it the same way."""
        rng = np.random.default_rng(stream_seed(self.config.seed, SLOT_SHIFTS, len(self.episodes)))
        return slot_displacement(self.config.slot_shift, rng)

    def _run_episode(self, window: collections.deque, bar: Any) -> None:
        """Plays training episode ``len(self.episodes)`` (or until ``config.steps``), learning as it goes."""
        config = self.config
        self._apply_grasp_schedule()
        shift = self._slot_shift() if config.slot_shift else None
        if shift is not None:
            self.env.get_wrapper_attr("workcell").move_slot(shift)
        evaluation_due = False
        index = len(self.episodes)
        frames: list[np.ndarray] | None = [] if config.video_every and index % config.video_every == 0 else None

        def record_frame(*_: Any) -> None:
            if frames is not None:
                frames.append(self.env.get_wrapper_attr("last_observation")["image"])

        interventions = 0
        oldest_frame: float | str = ""  # the episode's largest frame_age_ms ("" where the camera has no clock)

        def learn(step: Step) -> None:
            nonlocal evaluation_due, interventions, oldest_frame
            action = step.info.get("operator_action", step.action)  # the buffer keeps what the arm executed
            interventions += "operator_action" in step.info
            age = step.info.get("frame_age_ms")
            if age is not None:
                oldest_frame = age if oldest_frame == "" else max(oldest_frame, age)
            self.learner.add(
                Transition(
                    step.observation,
                    step.next_observation,
                    action,
                    step.reward,
                    step.terminated,
                    step.truncated,
                    operator="operator_action" in step.info,
                )
            )
            self.steps += 1
            record_frame()
            if "review_image" in step.info:  # the operator answered the pair's call, or called a success it missed
                inserted = step.info["review"] in ("confirmed", "missed")
                record_label(self.run_dir, len(self.episodes), step.info["review_image"], inserted)
            self._update()
            if self.vice is not None:
                loss = self.vice.after_step(self.steps, replay_buffer(self.agent))
                if loss is not None:
                    self.agent.logger.record("vice/loss", loss)
            if self.steps % config.eval_interval == 0:
                if self.eval_env is self.env:  # the arm is mid-episode: evaluate once this episode ends
                    evaluation_due = True
                else:
                    self._evaluate()
            bar.update(1)

        episode = run_episode(
            self.env,
            lambda observation, _: self._act(observation),
            stream_seed(config.seed, TRAIN_EPISODES, len(self.episodes)),
            on_reset=record_frame,
            on_step=learn,
            max_steps=config.steps - self.steps,
        )
        if frames:
            write_video(self.run_dir / VIDEOS_DIR / f"episode_{index:06d}.gif", frames)
        truth = self._ground_truth() if config.robot == "simulated" else {}  # read in the slot the episode met
        if shift is not None:
            self.env.get_wrapper_attr("workcell").move_slot(np.zeros(3))  # evaluations meet the taught slot
        if evaluation_due:
            self._evaluate()
        if episode.ended:
            window.append(episode.success)
            rate = float(np.mean(window))
            self.episodes.append(
                {
                    "step": self.steps,
                    "episode": len(self.episodes) + 1,
                    "success": episode.success,
                    "return": episode.episode_return,
                    "length": episode.steps,
                    "success_rate_100": rate,
                    **({"grasp_randomized": self.grasp_randomized} if config.grasp_schedule is not None else {}),
                    **({"robot_seconds": round(self._driver().elapsed, 3)} if config.robot is not None else {}),
                    **(
                        {"ended_by": episode.ending, "call_confidence": episode.info.get("call_confidence", "")}
                        if config.robot is not None
                        else {}
                    ),
                    **({"review": episode.review or ""} if config.review_success or config.success_key else {}),
                    **({"slot_shift_mm": round(1000 * float(np.hypot(*shift[:2])), 1)} if shift is not None else {}),
                    **(self._control_loop() if config.robot == "franka" else {}),
                    **({"frame_age_ms": oldest_frame} if config.robot == "franka" else {}),
                    **truth,
                    **({"interventions": interventions} if config.intervention is not None else {}),
                }
            )
            self.agent.logger.record("rollout/success_rate_100", rate)
            self.agent.logger.dump(self.steps)
            bar.set_postfix(success_100=f"{rate:.2f}")

    def train(self, resume: bool = False, progress: bool = True) -> dict[str, Any]:
        """Trains to ``config.steps`` (continuing a checkpoint with ``resume``); returns the summary."""
        try:
            return self._train(resume, progress)
        finally:
            self.close()

    def close(self) -> None:
        """Stops the learner (a child process in parallel mode), releases a robot's cell (the arm at rest,
        the camera closed) and gives this process its cores back."""
        self.learner.close()
        if self.config.robot is not None:
            self.env.close()
        if self.claimed_core is not None:
            release_core(self.claimed_core)
            self.claimed_core = None
        if os.sched_getaffinity(0) != self.affinity:
            os.sched_setaffinity(0, self.affinity)
            use_available_cores()

    def _train(self, resume: bool, progress: bool) -> dict[str, Any]:
        """:meth:`train` without the learner's shutdown."""
        from stable_baselines3.common.logger import configure
        from tqdm import tqdm

        if not resume:
            self._start()
            self._prefill()
        elif not self.try_resume():
            logger.warning("%s has no checkpoint to resume from yet: starting at step 0", self.run_dir)
            self._prefill()
        started = time.perf_counter() - self.wall_seconds
        self.agent.set_logger(configure(str(self.run_dir / "tensorboard"), ["tensorboard"]))
        window = collections.deque((e["success"] for e in self.episodes[-SUCCESS_WINDOW:]), maxlen=SUCCESS_WINDOW)
        next_checkpoint = (self.steps // self.config.checkpoint_interval + 1) * self.config.checkpoint_interval
        with tqdm(
            total=self.config.steps, initial=self.steps, desc="train-policy", unit="step", disable=not progress
        ) as bar:
            while self.steps < self.config.steps:
                self._run_episode(window, bar)
                self.wall_seconds = time.perf_counter() - started
                if self.steps >= next_checkpoint and self.steps < self.config.steps:
                    self.save_checkpoint()
                    next_checkpoint = (
                        self.steps // self.config.checkpoint_interval + 1
                    ) * self.config.checkpoint_interval
        if not self.evaluations or self.evaluations[-1]["step"] != self.steps:
            self._evaluate()
        self.wall_seconds = time.perf_counter() - started
        self.save_checkpoint()
        write_bytes(self.run_dir / POLICY_FILE, actor_bytes(self.agent))
        summary = {**self.summary(), "policy_sha256": sha256_of(self.run_dir / POLICY_FILE)}
        write_json(self.run_dir / SUMMARY_FILE, summary)
        logs = [name for name in LOG_FILES if (self.run_dir / name).is_file()]
        write_manifest(self.run_dir, "run", [*FINISHED_RUN_FILES, *logs], finished=True)
        return summary

    def summary(self) -> dict[str, Any]:
        """The run's figures."""
        last = self.episodes[-SUCCESS_WINDOW:]
        return {
            "steps": self.steps,
            "episodes": len(self.episodes),
            "final_success_rate_100": float(np.mean([e["success"] for e in last])) if last else 0.0,
            "steps_to_50": steps_to(0.5, self.episodes),
            "steps_to_80": steps_to(0.8, self.episodes),
            "steps_to_90": steps_to(0.9, self.episodes),
            "final_eval_success_rate": self.evaluations[-1]["success_rate"] if self.evaluations else None,
            "wall_seconds": round(self.wall_seconds, 1),
            **(
                {"grasp_switch_step": steps_to(self.config.grasp_schedule, self.episodes)}
                if self.config.grasp_schedule is not None
                else {}
            ),
            **(self._robot_time() if self.config.robot is not None else {}),
            **(
                {"final_inserted_rate_100": float(np.mean([e["inserted"] for e in last])) if last else 0.0}
                if self.config.robot == "simulated"
                else {}
            ),
        }

    def _robot_time(self) -> dict[str, float | None]:
        """A robot run's robot time (control periods, reset moves and evaluations), in hours: in all, and
        until the last 100 episodes' success rate first reached :data:`ROBOT_TIME_RATE`."""
        reached = next(
            (
                row["robot_seconds"]
                for row in self.episodes
                if row["episode"] >= SUCCESS_WINDOW and row["success_rate_100"] >= ROBOT_TIME_RATE
            ),
            None,
        )
        return {
            "robot_hours": round(self._driver().elapsed / 3600, 3),
            "robot_hours_to_84": None if reached is None else round(reached / 3600, 3),
        }


def check_buffer_fits(buffer_size: int, observation_size: int, action_size: int) -> None:
    """Refuses a replay buffer larger than this machine's memory, before it is allocated (float32
    observations and next observations, actions, reward, done and timeout flags per transition).

    Raises:
        ValueError: it would not fit; the message names the option and the largest size that would.
    """
    per_transition = 4 * (2 * observation_size + action_size + 3)
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if buffer_size * per_transition > memory:
        raise ValueError(
            f"--buffer-size {buffer_size:,} needs {buffer_size * per_transition / 2**30:,.1f} GiB, more than this "
            f"machine's {memory / 2**30:.1f} GiB: choose at most {memory // per_transition:,}"
        )


def load_finished_run(
    run_dir: Path, kept: KeptPolicy = "final", **env_kwargs: Any
) -> tuple[PolicyTrainConfig, gym.Env, Agent]:
    """A finished run's config, a fresh env built as its training env was (plus ``env_kwargs``, e.g.
    ``render_mode``), and its agent with the ``kept`` policy (:func:`~cfpred.rl.run_dir.kept_policy`; act with
    ``agent.policy.predict(observation, deterministic=True)``).

    Raises:
        FileNotFoundError: the run has no ``policy.msgpack`` (it has not been trained to the end).
        ValueError: its policy does not match the digest its summary recorded, or it does not keep the
            ``kept`` policy.
    """
    from cfpred.rl.wrappers import make_online_env

    run_dir = Path(run_dir)
    check_finished_run(run_dir)
    config = read_run_config(run_dir)  # checked above
    actor, _ = kept_policy(run_dir, kept)
    env = make_online_env(config, load_gvf(config.gvf_dir) if config.gvf_dir else None, **env_kwargs)
    agent = build_agent(config.algo, env, {**config.agent_kwargs(), "buffer_size": 1})
    set_actor(agent, actor, noise_key=True)
    return config, env, agent


def train_policy(
    config: PolicyTrainConfig,
    run_dir: Path,
    resume: bool = False,
    progress: bool = True,
    prior_dataset: OfflineDataset | None = None,
) -> dict[str, Any]:
    """Trains (or resumes) a policy run; returns its summary.

    ``prior_dataset`` is ``config.prior_data``'s dataset when the caller has it loaded already (the
    pipeline's), so that it is not read again (:func:`cfpred.rl.prior.prior_transitions`).

    On a robot, Ctrl+C is the abort key from the start (:class:`~cfpred.robot.abort.AbortKey`): the arm is
    brought to rest at the next step or reset and :class:`~cfpred.robot.abort.RunAborted` raised; ``--resume``
    continues from the last checkpoint. With ``success_key``, Ctrl+\\ is the operator's success key
    (:class:`~cfpred.robot.success_key.SuccessKey`).

    Raises:
        DirectoryLockedError: another process is training in ``run_dir`` (checked before anything is built).
        RunAborted: the operator pressed Ctrl+C on a robot run.
    """
    with directory_lock(run_dir):
        claim_output(Path(run_dir), "run")
        if resume:
            check_resumable(Path(run_dir))
        with (
            AbortKey() if config.robot is not None else contextlib.nullcontext(),
            SuccessKey() if config.success_key else contextlib.nullcontext(),
        ):
            return PolicyTrainer(config, run_dir, prior_dataset).train(resume=resume, progress=progress)
