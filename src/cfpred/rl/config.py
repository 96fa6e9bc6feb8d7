"""The configuration of a policy-training run: the one place its defaults are written.

Light on purpose (no JAX, torch, gymnasium or SB3 import), so that the ``cfpred`` command builds its options from it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path
from typing import Any, Literal

from cfpred.devices import DEFAULT_DEVICE, check_device_name
from cfpred.rl.rewards import REWARDS
from cfpred.rl.states import STATES
from cfpred.robot.cells import check_slot_shift
from cfpred.robot.gripper import HAND_OPENING
from cfpred.robot.interventions import INTERVENTIONS

OPERATOR_FRACTION = 0.5
"""The share of each minibatch drawn from the operator's transitions once there are any (HIL-SERL samples
half of each batch from its demonstration buffer, as RLPD does from its offline data)."""

AlgorithmName = Literal["sac", "crossq", "tqc"]
ALGORITHMS: tuple[AlgorithmName, ...] = ("sac", "crossq", "tqc")
PIXEL_ALGORITHMS: tuple[AlgorithmName, ...] = ("sac", "crossq")
"""The algorithms with a pixel learner (:mod:`cfpred.rl.pixels`), for states read as pixels."""
RobotName = Literal["simulated", "franka"]
ROBOTS: tuple[RobotName, ...] = ("simulated", "franka")
"""The robots ``train-policy`` can train on through the real-robot env (``PegInHoleRealEnv``); the same names
as :data:`cfpred.robot.cells.CELLS`."""


@dataclasses.dataclass(frozen=True)
class PolicyTrainConfig:
    """Everything that decides a policy-training run (saved as ``config.json``).

    Attributes:
        gvf: Directory of the frozen GVF model; needed when the state or the reward reads psi.
        state: The policy's representation, a name in :data:`cfpred.rl.states.STATES` (``psi``: the paper's
            counterfactual predictions; ``true_pose``: the simulator's pose, the upper bound;
            ``classifier_features``, ``pose_features`` and ``end_to_end``: the paper's baselines).
        state_model: The directory of the state's own model (``cfpred train-representation``), for the
            states that need one.
        reward: The reward, a name in :data:`cfpred.rl.rewards.REWARDS` (``auxiliary``: the paper's alpha,
            ``terminal``: +-success_reward at the episode's end, ``oracle``: a staged dense reward on the
            simulator's poses, ``vice``: log D(s') of a success classifier trained during the run, which
            needs ``prior_data`` and the synchronous learner).
        steps: Online env steps.
        continued_at: The steps at which the run had ended before it was continued to ``steps`` (``--resume``
            with more ``--steps`` on a finished run; the trainer sets it, from the run's ``config.json``). At
            each, the last episode was cut and the policy evaluated, so a continued run is not step for step
            the run that went to ``steps`` at once, and the two are told apart.
        seed: Seed of the agent, the env's episodes and the evaluation episodes.
        algo: The learner: ``sac``, ``crossq`` (no target networks, batch renormalisation) or ``tqc``
            (truncated quantile critics), all from SBX.
        lam: lambda of the auxiliary reward exp(-lambda ||psi||).
        success_reward: Reward on success (and, negated, of a failure under the terminal reward).
        vice_interval: Env steps between updates of VICE's classifier, each followed by a relabelling of the
            replay buffer (``--reward vice``; ``cfpred.rl.vice``).
        alpha_offset: Subtracted from alpha on steps without success (see ``AuxiliaryReward``); 0 is the
            paper's literal auxiliary reward.
        stop_penalty: On a robot run, a safety stop or a reflex ends the episode as a failure: reward
            -stop_penalty and a terminal transition, online and in the prior data (``StopPenaltyWrapper``).
            None keeps a stop a truncation, bootstrapped from the retracted arm's state with the reward's own
            value (the paper does not say how its arm's stops entered the learning).
        action_scale: The policy's unit action as a fraction of the env's (1 rad/s); see
            ``ScaledActionWrapper``. The agent's early, nearly uniform actions at full scale carry the arm out
            of the offline data's states within a few steps, where psi says nothing.
        include_force: Put the joint torques F_t into the state (False: the paper's ablation).
        pixel_shift: Pixels of DrQ's random shift of the images in every update, for a state read as pixels
            (``end_to_end``; other states do not read it): DrQ's 4 on 84-pixel images, scaled to the arm's 28
            (1.33) and rounded up. 0 turns it off.
        hidden_sizes: Hidden layers of the actor and the critics; () is a purely linear actor and critic.
        layer_norm: Layer normalisation in the critics (stabilises high update-to-data ratios).
        learning_rate: Adam step size of actor, critics and temperature.
        buffer_size: Replay buffer capacity.
        batch_size: Minibatch size.
        gamma: Discount of the control task.
        tau: Polyak coefficient of the critics' targets (SAC and TQC; CrossQ has no target networks).
        n_steps: Length of the n-step returns in the critics' targets (1: one-step TD).
        learning_starts: Steps of uniform random actions before updates start.
        target_entropy: The policy entropy the temperature steers to; None is -dim(actions).
        train_freq: Env steps between updates.
        gradient_steps: Gradient steps per update: the update-to-data ratio is gradient_steps / train_freq.
            One JIT-compiled call runs them all, so train_freq = gradient_steps = 4 costs less time than
            1 and 1 at the same ratio.
        parallel: Run the gradient steps in a child process on a second core while this process acts (see
            ``cfpred.rl.learners``): the policy then acts one update (``train_freq`` steps) later than in the
            synchronous mode, and the run is as deterministic.
        learner_address: With ``parallel``, run the gradient steps in a Ray actor instead of a child process:
            on the cluster at this address (``ray start --head`` prints it), on its host with the
            ``cfpred_learner`` resource if it has one (``local``: a cluster started in this process); the
            same protocol and policy as the child process's (``cfpred.rl.ray_learner``). Where the learner
            runs does not decide the run: a run resumes at another address.
        device: Where the gradient steps run (JAX's device: ``cpu``, ``cuda`` or ``cuda:N``; ``cfpred.devices``):
            in this process with the synchronous learner, where the policy then acts too; in the learner's
            process (or Ray actor) with ``parallel``, the acting policy staying on this process's CPU. A GPU
            gives the same updates in other floating-point rounding, so the device is part of the run.
        prior_data: A dataset directory (usually the one the GVF learned from) whose transitions prefill the
            replay buffer before the first online step (``cfpred.rl.prior``), as RLPD and SERL do with prior
            data; None learns from online data alone (the paper describes online samples only).
        eval_interval: Steps between deterministic evaluations.
        eval_episodes: Episodes per evaluation.
        checkpoint_interval: Steps between checkpoints (taken at the first episode end past each interval).
        robot: None trains on the simulator's env; ``simulated`` on the real robot's env
            (:class:`~cfpred.envs.peg_in_hole_real.PegInHoleRealEnv`) on the simulated workcell: the slot
            fixed at the centre, the taught target, success from two classifiers, the safety monitor;
            ``franka`` the same env on the Franka at ``robot_host`` (:mod:`cfpred.robot.cells`).
        robot_host: The Franka's FCI address (``franka`` only).
        camera: The Franka's wrist camera (``franka`` only): realsense, realsense:SERIAL, opencv:INDEX or workcell
            (:data:`cfpred.robot.cells.CAMERA_HELP` says what each is).
        target: The taught target file (``cfpred robot teach``), for ``robot``.
        success_classifiers: A ``cfpred train-success-classifier`` directory (``first/``, ``second/``), for
            ``robot``.
        torque_noise_std: Std (Nm) of white noise on the simulated workcell's torque estimate (``robot``
            ``simulated`` only: a Franka's noise is its own).
        torque_bias: Constant offset (Nm) of that estimate on every joint (the same).
        torque_thresholds: The safety monitor's stop thresholds (Nm, 7) on the robot's external torques
            (``robot`` only); None: :class:`~cfpred.robot.safety.SafetyLimits`'s.
        success_frames: Frames in a row on which the success classifiers must agree before the episode ends
            in success (``robot`` only): more than one lets the peg go on down while they wait.
        review_success: Put each success the classifier pair calls to the cell's reviewer with the arm held
            (``robot`` only): the operator on the Franka, the simulator's ground truth on the simulated
            workcell. An overruled call ends the episode as a failure; every answer is kept with its image
            in ``RUN/operator_labels`` for the pair's next training (:mod:`cfpred.robot.labels`).
        review_below: With ``review_success``, put only the doubtful calls to the reviewer: those whose
            confidence (the pair's smaller probability, least over the call's frames; ``call_confidence`` in
            episodes.csv) is below this; the others end in success unasked. None reviews every call.
        success_key: Let the operator end an episode in success that the classifier pair does not call (a peg
            the operator sees inserted: :mod:`cfpred.robot.success_key`, Ctrl+\\ on the Franka; on the
            simulated workcell an operator who presses it the moment the peg is in), its image kept as a
            success label (robot only).
        grasp_schedule: The success rate of the last 100 training episodes at which the grasp, held at the
            nominal grasp until then, starts to be drawn from the env's ranges (the paper's real-world
            protocol: 0.84); None draws it from the ranges from the first episode.
        grasp_width: The peg's width (m) at which the hand grasps it at each grasp change, after it is fed
            between the open fingers (``robot`` only; :mod:`cfpred.robot.gripper`): by the operator on the
            Franka, by the simulated workcell itself on its own fingers; None: the peg is re-seated by hand
            (Franka) or placed (simulated workcell), and no gripper is used.
        intervention: The operator's input device for corrections during training (``robot`` only;
            :mod:`cfpred.robot.interventions`): ``spacemouse``; while it is moved, its twist replaces the
            policy's action and the replay buffer stores the operator's action. None: no interventions.
        operator_fraction: With an ``intervention`` device, the share of each minibatch drawn from the
            operator's transitions once there are any (:mod:`cfpred.rl.operator_buffer`; HIL-SERL's half);
            0 samples them as any other. Refused without a device, and with ``n_steps`` above 1.
        live_view: The port of a page on this machine (``http://127.0.0.1:PORT/``) that shows the wrist camera's
            newest image and the step, for the operator (``robot`` only; :mod:`cfpred.robot.live_view`); 0
            takes a free port, which the log names. None: no page.
        slot_shift: Radius (m) of the disc from which each training episode's slot displacement is drawn
            (uniform over its area, ``robot`` only): the slot moved from where the target was taught, before
            the episode starts, and put back for evaluations. The paper trains with the slot fixed (0); on the
            Franka each move is the operator's, asked at the terminal.
        video_every: Write every N-th training episode's eye-in-hand frames as ``RUN/videos/episode_N.gif``
            (the operator's record of what the arm did, N counted from 0); 0 writes none.
        psi_gammas: The discounts whose predictions the ``psi`` state keeps (each one of the GVF's gammas);
            None keeps all of them. Dropping a horizon from the state (not from the auxiliary reward, which
            reads all of psi) is the ablation that says which predictions the policy learns from
            (docs/online_learning.md, *which horizons the policy uses*).
        env_kwargs: Extra arguments of the peg-in-hole env.
    """

    gvf: str | None = None
    state: str = "psi"
    state_model: str | None = None
    reward: str = "auxiliary"
    steps: int = 200_000
    continued_at: tuple[int, ...] = ()
    seed: int = 0
    algo: AlgorithmName = "sac"
    lam: float = 0.3
    success_reward: float = 10.0
    vice_interval: int = 1000
    alpha_offset: float = 1.0
    stop_penalty: float | None = None
    action_scale: float = 0.3
    include_force: bool = True
    pixel_shift: int = 2
    hidden_sizes: tuple[int, ...] = (64, 64)
    layer_norm: bool = False
    learning_rate: float = 3e-4
    buffer_size: int = 200_000
    batch_size: int = 256
    gamma: float = 0.99
    tau: float = 0.005
    n_steps: int = 1
    learning_starts: int = 1_000
    target_entropy: float | None = None
    train_freq: int = 1
    gradient_steps: int = 1
    parallel: bool = False
    learner_address: str | None = None
    device: str = DEFAULT_DEVICE
    prior_data: str | None = None
    eval_interval: int = 10_000
    eval_episodes: int = 10
    checkpoint_interval: int = 10_000
    robot: RobotName | None = None
    robot_host: str | None = None
    camera: str = "realsense"
    target: str | None = None
    success_classifiers: str | None = None
    torque_noise_std: float = 0.0
    torque_bias: float = 0.0
    torque_thresholds: tuple[float, ...] | None = None
    success_frames: int = 1
    review_success: bool = False
    review_below: float | None = None
    success_key: bool = False
    grasp_schedule: float | None = None
    grasp_width: float | None = None
    intervention: str | None = None
    operator_fraction: float = OPERATOR_FRACTION
    live_view: int | None = None
    slot_shift: float = 0.0
    psi_gammas: tuple[float, ...] | None = None
    video_every: int = 0
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (
            "steps",
            "buffer_size",
            "batch_size",
            "train_freq",
            "gradient_steps",
            "n_steps",
            "eval_interval",
            "eval_episodes",
            "checkpoint_interval",
            "vice_interval",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        object.__setattr__(self, "continued_at", tuple(int(step) for step in self.continued_at))  # JSON: a list
        ends = (0, *self.continued_at, self.steps)
        if any(later <= earlier for earlier, later in itertools.pairwise(ends)):
            raise ValueError(
                f"continued_at must rise from above 0 to below steps ({self.steps}), got {list(self.continued_at)}"
            )
        if self.state not in STATES:
            raise ValueError(f"unknown state {self.state!r}; choose one of {', '.join(STATES)}")
        if self.reward not in REWARDS:
            raise ValueError(f"unknown reward {self.reward!r}; choose one of {', '.join(REWARDS)}")
        if REWARDS[self.reward].learns_online and self.prior_data is None:
            raise ValueError(
                f"reward {self.reward!r} learns success from the prior data's successes: give --prior-data"
            )
        check_device_name(self.device)
        if self.learner_address is not None and not self.parallel:
            raise ValueError("a learner on Ray (--learner-address) is the parallel learner's: add --parallel")
        if REWARDS[self.reward].learns_online and self.parallel:
            raise ValueError(f"reward {self.reward!r} relabels the replay buffer in this process: drop --parallel")
        if STATES[self.state].needs_model and self.state_model is None:
            raise ValueError(f"state {self.state!r} reads a trained model: give its directory (--state-model)")
        if self.needs_gvf and self.gvf is None:
            raise ValueError(f"state {self.state!r} with reward {self.reward!r} reads psi: give the GVF (--gvf)")
        if self.algo not in ALGORITHMS:
            raise ValueError(f"unknown algo {self.algo!r}; choose one of {', '.join(ALGORITHMS)}")
        if self.pixel_side is not None and self.algo not in PIXEL_ALGORITHMS:
            raise ValueError(
                f"state {self.state!r} learns from pixels with {' or '.join(PIXEL_ALGORITHMS)} only "
                f"(cfpred.rl.pixels), not {self.algo!r}"
            )
        if self.pixel_side is not None and not 0 <= self.pixel_shift < self.pixel_side:
            raise ValueError(f"pixel_shift must be in [0, {self.pixel_side}) pixels, got {self.pixel_shift}")
        if not (math.isfinite(self.lam) and self.lam > 0):
            raise ValueError(f"lam must be positive and finite, got {self.lam}")
        if not 0 < self.action_scale <= 1:
            raise ValueError(f"action_scale must be in (0, 1], got {self.action_scale}")
        if self.target_entropy is not None and not math.isfinite(self.target_entropy):
            raise ValueError(f"target_entropy must be finite or None, got {self.target_entropy}")
        if self.stop_penalty is not None:
            if not (math.isfinite(self.stop_penalty) and self.stop_penalty >= 0):
                raise ValueError(f"stop_penalty must be a non-negative number or None, got {self.stop_penalty}")
            if self.robot is None:
                raise ValueError("stop_penalty penalises the robot's safety stops (--robot); the simulator has none")
            if REWARDS[self.reward].learns_online:
                raise ValueError(
                    f"reward {self.reward!r} takes the terminal transitions for successes: it cannot go with "
                    "stop_penalty, which makes a stop terminal"
                )
        if self.robot is not None:
            if self.robot not in ROBOTS:
                raise ValueError(f"unknown robot {self.robot!r}; choose one of {', '.join(ROBOTS)}")
            if self.target is None or self.success_classifiers is None:
                raise ValueError(
                    "a run on the robot needs its taught target and success classifiers (--target, "
                    "--success-classifiers)"
                )
            if self.env_kwargs:
                raise ValueError(f"env_kwargs set the simulator's env, not the robot's: got {self.env_kwargs}")
            if not (math.isfinite(self.torque_noise_std) and self.torque_noise_std >= 0):
                raise ValueError(f"torque_noise_std must be a non-negative number (Nm), got {self.torque_noise_std}")
            if not math.isfinite(self.torque_bias):
                raise ValueError(f"torque_bias must be finite (Nm), got {self.torque_bias}")
            if self.robot == "franka":
                if not self.robot_host:
                    raise ValueError("a run on the Franka needs its FCI address (--host, or $CFPRED_ROBOT_IP)")
                if self.torque_noise_std or self.torque_bias:
                    raise ValueError("torque noise and bias are simulated on the simulated workcell only")
        elif self.torque_noise_std or self.torque_bias or self.torque_thresholds is not None:
            raise ValueError(
                "torque noise, bias and thresholds are the robot's (--robot); the simulator's torques are exact "
                "and it has no safety monitor"
            )
        elif self.success_frames != 1:
            raise ValueError("success_frames counts the robot's success classifiers' calls (--robot)")
        elif self.review_success:
            raise ValueError("review_success reviews the robot's success classifiers' calls (--robot)")
        elif self.slot_shift:
            raise ValueError("slot_shift moves the robot cell's slot (--robot); the simulator's is its env's draw")
        if self.success_key and self.robot is None:
            raise ValueError("success_key calls a success the robot's classifier pair missed: it needs --robot")
        if self.review_below is not None and not (self.review_success and 0.5 < self.review_below <= 1):
            raise ValueError(
                "review_below bounds which of the pair's calls --review-success puts to the reviewer: it needs "
                f"review_success and a confidence in (0.5, 1] (the pair calls above 0.5), got {self.review_below!r} "
                f"with review_success {self.review_success}"
            )
        check_slot_shift(self.slot_shift)
        if isinstance(self.success_frames, bool) or not isinstance(self.success_frames, int) or self.success_frames < 1:
            raise ValueError(f"success_frames must be a whole number >= 1, got {self.success_frames!r}")
        if self.torque_thresholds is not None:
            from cfpred.robot.safety import SafetyLimits  # its check, once: 7 positive finite Nm values

            limits = SafetyLimits.with_torque_thresholds(self.torque_thresholds)
            object.__setattr__(self, "torque_thresholds", limits.torque_thresholds)
        if self.robot != "franka" and self.robot_host is not None:
            raise ValueError("--host names a Franka: it goes with --robot franka")
        if self.grasp_width is not None and (self.robot is None or not 0 < self.grasp_width < HAND_OPENING):
            raise ValueError(
                f"grasp_width is the peg's width (m, under the Franka Hand's {HAND_OPENING} m opening) for a "
                f"robot cell's gripper (--robot), got {self.grasp_width} with robot {self.robot}"
            )
        if self.intervention is not None and (self.robot is None or self.intervention not in INTERVENTIONS):
            raise ValueError(
                f"intervention names the operator's input device on a robot run (--robot): one of "
                f"{', '.join(INTERVENTIONS)}; got {self.intervention!r} with robot {self.robot}"
            )
        if self.operator_fraction != OPERATOR_FRACTION and self.intervention is None:
            raise ValueError("operator_fraction samples the operator's transitions: it goes with --intervention")
        if not 0 <= self.operator_fraction < 1:
            raise ValueError(f"operator_fraction must be in [0, 1), got {self.operator_fraction}")
        if self.operator_fraction and self.intervention is not None and self.n_steps > 1:
            raise ValueError(
                "the operator's transitions are sampled one step at a time: n_steps must be 1 with "
                f"--intervention (or set operator_fraction to 0), got {self.n_steps}"
            )
        if self.live_view is not None and (self.robot is None or not 0 <= self.live_view <= 65535):
            raise ValueError(
                f"live_view is the port (0 to 65535; 0: a free one) of a robot run's page (--robot), got "
                f"{self.live_view!r} with robot {self.robot}"
            )
        if self.grasp_schedule is not None and not 0 < self.grasp_schedule <= 1:
            raise ValueError(f"grasp_schedule must be a success rate in (0, 1], got {self.grasp_schedule}")
        if self.video_every < 0:
            raise ValueError(f"video_every must be >= 0 (0 writes no video), got {self.video_every}")
        if self.video_every and not (STATES[self.state].needs_image or self.needs_gvf or self.robot is not None):
            raise ValueError(f"state {self.state!r} with reward {self.reward!r} renders no images: no video to write")
        if self.psi_gammas is not None:
            if self.state != "psi":
                raise ValueError(f"psi_gammas chooses horizons of the psi state, not of state {self.state!r}")
            gammas = tuple(float(g) for g in self.psi_gammas)
            if not gammas or len(set(gammas)) != len(gammas) or not all(0 <= g < 1 for g in gammas):
                raise ValueError(
                    f"psi_gammas must be distinct discounts in [0, 1), at least one; got {self.psi_gammas}"
                )
            object.__setattr__(self, "psi_gammas", gammas)
        if any(int(h) < 1 for h in self.hidden_sizes):
            raise ValueError(f"hidden sizes must be >= 1, got {self.hidden_sizes}")
        object.__setattr__(self, "hidden_sizes", tuple(int(h) for h in self.hidden_sizes))

    @property
    def needs_gvf(self) -> bool:
        """Whether the state or the reward reads psi, so that the run needs the GVF."""
        return STATES[self.state].needs_psi or REWARDS[self.reward].needs_psi

    @property
    def pixel_side(self) -> int | None:
        """The image side of a state that the agent's networks read as pixels (``end_to_end``), else None."""
        return getattr(STATES[self.state], "pixel_side", None)

    @property
    def gvf_dir(self) -> Path | None:
        """The GVF model directory the run reads, or None when neither its state nor its reward reads psi."""
        return Path(self.gvf) if self.gvf is not None and self.needs_gvf else None

    def agent_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the SBX algorithm (after the policy and the env) for this run."""
        kwargs: dict[str, Any] = {
            "learning_rate": self.learning_rate,
            "buffer_size": self.buffer_size,
            "batch_size": self.batch_size,
            "gamma": self.gamma,
            "learning_starts": self.learning_starts,
            "train_freq": self.train_freq,
            "gradient_steps": self.gradient_steps,
            "n_steps": self.n_steps,
            "seed": self.seed,
            "verbose": 0,
            "target_entropy": "auto" if self.target_entropy is None else self.target_entropy,
            "policy_kwargs": {
                "net_arch": {"pi": list(self.hidden_sizes), "qf": list(self.hidden_sizes)},
                "layer_norm": self.layer_norm,
                **(
                    {"pixel_side": self.pixel_side, "pixel_shift": self.pixel_shift}
                    if self.pixel_side is not None
                    else {}
                ),
            },
        }
        if self.algo != "crossq":
            kwargs["tau"] = self.tau
        if self.intervention is not None and self.operator_fraction:
            from cfpred.rl.operator_buffer import OperatorReplayBuffer  # SB3's: not at this light module's top

            kwargs["replay_buffer_class"] = OperatorReplayBuffer
            kwargs["replay_buffer_kwargs"] = {"operator_fraction": self.operator_fraction}
        return kwargs
