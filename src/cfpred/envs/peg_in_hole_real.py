"""Gymnasium environment for the real robot: peg-in-hole from what a Franka and a wrist camera give.

The same task, spaces and step rate as :class:`~cfpred.envs.peg_in_hole.PegInHoleEnv`, but with nothing
privileged: the cumulant is the taught target seen from the end-effector (the robot's own kinematics),
success comes from image classifiers, and resets move the arm to random joint configurations around the
taught target. It runs on any :class:`~cfpred.robot.driver.RobotDriver` and
:class:`~cfpred.robot.driver.Camera`: the Franka and its camera, or the MuJoCo scene behind the same
interfaces (:mod:`cfpred.robot.simulated`), which is how it is tested here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from cfpred.envs.interface import action_space, clipped_action, draw_approach, observation_space
from cfpred.robot.abort import check_abort
from cfpred.robot.driver import Camera, CameraFault, RobotDriver, RobotFault, RobotReading
from cfpred.robot.safety import SafetyLimits, SafetyMonitor, Violation
from cfpred.robot.success import ScoredDetector, SuccessDetector
from cfpred.robot.target import TaughtTarget
from cfpred.sim.kinematics import ARM_DOF, PandaKinematics
from cfpred.sim.robot import JOINT_VELOCITY_LIMITS
from cfpred.task import IMAGE_SIZE

INFO_KEYS = (
    "relative_pose",
    "is_success",
    "safety_stop",
    "robot_fault",
    "ended_by",
    "reward_success",
    "review",
    "frame_age_ms",
)
"""What the env's ``info`` holds (the class docstring's table)."""

MAX_FRAME_AGE = 2 / 30
"""How much older (s) than the state it is paired with a frame may be: two frame periods of a 30 frames/s
camera. An older frame shows the arm as it was more than a control period before the state (and F_t) it
goes with: the camera dropped frames or handed back a queued one."""
FRAME_READS = 3
"""Frames read for one observation before a stale camera is a :class:`~cfpred.robot.driver.CameraFault`."""


class PegInHoleRealEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """Franka peg-in-hole on a robot driver, a camera, a taught target and a success detector.

    ## Spaces
    As :class:`~cfpred.envs.peg_in_hole.PegInHoleEnv` (``cfpred.envs.interface``): normalised joint
    velocities in; image, joints, torques (the driver's ``tau_ext`` estimate) and the previous action out.

    ## Info

    | key | meaning |
    |-----|---------|
    | relative_pose | (6,) the taught target seen from the end-effector: position (m), rotation vector (rad) |
    | is_success | whether the success detector sees the peg inserted (:mod:`cfpred.robot.success`) |
    | safety_stop | why the safety monitor stopped the arm this step (the episode is truncated), or None |
    | robot_fault | the driver's fault this step (a reflex; the episode is truncated), or None |
    | ended_by | what ended the episode (success, torque stop, joint N, workspace stop, reflex, overruled) |
    | reward_success | the success term of the reward |
    | review | the answer to the detector's success call (confirmed, overruled), missed (a success it missed), or None |
    | frame_age_ms | how much older the image is than the state read with it (ms; negative: newer), or None |

    On a step with a review, ``info["review_image"]`` is also the image the reviewer was shown (or, for a
    missed success, the image of the step the operator called it on). On a step where a detector that scores
    its judgement (:class:`~cfpred.robot.success.ScoredDetector`: the classifier pair) calls success,
    ``info["call_confidence"]`` is its least confidence over the call's ``success_frames`` frames.

    Each image is paired with the state read just before it: a frame more than :data:`MAX_FRAME_AGE` older
    than that state is read again, up to :data:`FRAME_READS` times, then the step raises ``CameraFault``.

    ## Starting state
    A peg start pose ``start_distance_range`` from the taught target, above it, tilted up to
    ``start_tilt_max`` and yawed within ``start_yaw_range`` (drawn from ``self.np_random``), reached by the
    robot's own inverse kinematics with a randomised elbow posture; kept only within joint limits and the
    workspace box. The arm first lifts ``safety.retract_height`` out of wherever it is.

    ## Episode end
    ``terminated`` on detected success; ``truncated`` on a safety stop or a robot fault (after the arm
    has stopped and lifted), and by the time limit of the caller's ``TimeLimit`` wrapper. With a
    ``success_review``, each success the detector calls is first put to the reviewer with the arm held:
    confirmed, it ends the episode as success; overruled, as a failure (``truncated``, no success reward);
    with ``review_below``, only the calls whose ``call_confidence`` is below it are put (the rest end in
    success unasked). With ``missed_success``, it is asked at each step that the detector sees no success
    and no stop ended: True ends the episode as success (the operator saw the peg in; review ``missed``).

    ## Arguments

    | argument | default | meaning |
    |----------|---------|---------|
    | driver | | the robot (:class:`~cfpred.robot.driver.RobotDriver`) |
    | camera | | the wrist camera; its frames must be ``image_size`` square |
    | target | | the taught target (:class:`~cfpred.robot.target.TaughtTarget`) |
    | success_detector | | success from the image (``ClassifierPair``) or the pose (``KinematicSuccess``) |
    | image_size | 84 | side of the square camera image |
    | max_joint_velocity | 1.0 | joint velocity (rad/s) of a unit action, capped at Franka's limits |
    | success_reward | 1.0 | reward on success |
    | safety | SafetyLimits() | command limits, workspace box, torque thresholds |
    | start_distance_range | (0.05, 0.2) | distance of the start pose from the target (m) |
    | start_tilt_max | 0.2 | largest start tilt from the target's axis (rad) |
    | start_yaw_range | (-0.3, 0.3) | start yaw about the target's axis (rad) |
    | success_frames | 1 | frames in a row on which the detector must see success before it counts |
    | success_review | None | asked, with the image, whether the peg is in truth inserted when the detector says so |
    | missed_success | None | asked at the other steps whether the operator called a success the detector missed |
    | review_below | None | with ``success_review``: ask only of the calls a scored detector is less sure of than this |

    Raises:
        ValueError: a detector that reads another image size, bad ranges, ``success_frames`` below 1, or
            ``review_below`` without a review or a detector that scores its calls.
    """

    metadata: dict[str, Any] = {"render_modes": [], "render_fps": 30}  # noqa: RUF012

    _MAX_RESET_DRAWS = 200

    def __init__(
        self,
        driver: RobotDriver,
        camera: Camera,
        target: TaughtTarget,
        success_detector: SuccessDetector,
        image_size: int = IMAGE_SIZE,
        max_joint_velocity: float = 1.0,
        success_reward: float = 1.0,
        safety: SafetyLimits = SafetyLimits(),
        start_distance_range: tuple[float, float] = (0.05, 0.2),
        start_tilt_max: float = 0.2,
        start_yaw_range: tuple[float, float] = (-0.3, 0.3),
        success_frames: int = 1,
        success_review: Callable[[np.ndarray], bool] | None = None,
        missed_success: Callable[[], bool] | None = None,
        review_below: float | None = None,
    ) -> None:
        if success_detector.image_size not in (None, image_size):
            raise ValueError(
                f"the success detector reads {success_detector.image_size}-pixel images, the env gives {image_size}"
            )
        if not (np.isfinite(max_joint_velocity) and max_joint_velocity > 0):
            raise ValueError(f"max_joint_velocity must be a positive number (rad/s), got {max_joint_velocity!r}")
        low, high = start_distance_range
        if not 0 <= low <= high <= 0.4 or not 0 <= start_tilt_max <= 0.5:
            raise ValueError(
                f"start_distance_range must lie in [0, 0.4] m and start_tilt_max in [0, 0.5] rad, got "
                f"{start_distance_range} and {start_tilt_max}"
            )
        self.driver, self.camera, self.target = driver, camera, target
        if success_frames < 1:
            raise ValueError(f"success_frames must be >= 1, got {success_frames!r}")
        self.success_detector = success_detector
        self.success_frames = success_frames
        self.success_review = success_review
        self.missed_success = missed_success
        self._seen_success = 0  # frames in a row on which the detector saw success
        self._scorer = success_detector if isinstance(success_detector, ScoredDetector) else None
        if review_below is not None and (success_review is None or self._scorer is None):
            raise ValueError(
                "review_below picks the calls to review by the detector's confidence: it needs a success_review "
                "and a detector that scores its calls (a ScoredDetector, such as the classifier pair)"
            )
        self.review_below = review_below
        self._streak_confidence = 1.0  # the scored detector's least confidence over those frames
        self._frame_age: float | None = None  # the last image's age against its state (s)
        self.image_size = image_size
        self.velocity_scale = np.minimum(max_joint_velocity, JOINT_VELOCITY_LIMITS)
        self.success_reward = success_reward
        self.safety = SafetyMonitor(safety, driver.control_period)
        self.start_distance_range, self.start_tilt_max = start_distance_range, start_tilt_max
        self.start_yaw_range = start_yaw_range
        self.kinematics = PandaKinematics()
        self.action_space = action_space()
        # gymnasium types Dict as Space[dict[str, Space]] (of its subspaces, not of its samples)
        self.observation_space = observation_space(self.kinematics.joint_limits, image_size, True)  # type: ignore[assignment]
        self._prev_action = np.zeros(ARM_DOF, dtype=np.float32)
        self._started = False
        self._ended = False

    # ------------------------------------------------------------------ Gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Lifts out, then moves to a random start around the target (see the class docstring).

        Raises:
            RobotFault: the robot cannot recover from a fault.
            RuntimeError: no start pose within the limits in ``_MAX_RESET_DRAWS`` draws.
            RunAborted: the operator pressed Ctrl+C (:mod:`cfpred.robot.abort`); the arm is at rest.
        """
        super().reset(seed=seed)
        check_abort(self.driver)
        if not self.driver.recover():
            raise RobotFault("the robot did not recover from its error: check it (user stop, Desk) and reset again")
        reading = self._retract(self.driver.stop())
        start = self._draw_start(reading.joints)
        reading = self.driver.move_to_joints(start)
        self.safety.reset()
        self._prev_action = np.zeros(ARM_DOF, dtype=np.float32)
        self._reading = reading
        self._started, self._ended = True, False
        self._seen_success = 0
        observation, success = self._observe(reading)
        return observation, self._info(reading, success, None, None, called=success)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Sends one safety-limited joint-velocity command for one control period.

        Raises:
            RunAborted: the operator pressed Ctrl+C (:mod:`cfpred.robot.abort`); the arm is at rest.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode ended: call reset() before step()")
        check_abort(self.driver)
        clipped = clipped_action(action)
        _, jacobian = self.kinematics.ee_transform_and_jacobian(self._reading.joints)  # the last step's reading
        command = self.safety.limit(clipped * self.velocity_scale, self._reading.ee_pose[:3, 3], jacobian[:3])
        self._prev_action = clipped.astype(np.float32)
        fault: str | None = None
        stop: Violation | None = None
        movable = True
        try:
            reading = self.driver.command_joint_velocities(command)
            stop = self.safety.violation(reading)
        except RobotFault as error:
            fault = str(error)
            movable = self.driver.recover()  # False under the user stop: reset() then says so
            reading = self.driver.read()
        if (stop is not None or fault is not None) and movable:
            reading = self._retract(self.driver.stop())
        observation, called = self._observe(reading)
        success = called
        review: str | None = None
        doubtful = self.review_below is None or self._streak_confidence < self.review_below
        if success and self.success_review is not None and doubtful:
            reading = self.driver.stop()  # held while the reviewer looks
            success = bool(self.success_review(observation["image"]))
            review = "confirmed" if success else "overruled"
        elif self.missed_success is not None and stop is None and fault is None and self.missed_success():
            success, review = True, "missed"
        truncated = stop is not None or fault is not None or review == "overruled"
        self._ended = success or truncated
        reward = self.success_reward if success else 0.0
        self._reading = reading
        info = self._info(reading, success, stop, fault, review, observation["image"], called)
        return observation, reward, success, truncated, info

    def hold(self) -> RobotReading:
        """Stops the arm mid-episode (while someone changes the world, Fig. 7's tests) so that the next
        command starts from rest under the acceleration limit."""
        self.safety.reset()
        self._reading = self.driver.stop()
        return self._reading

    def close(self) -> None:
        """Stops the arm and releases the camera."""
        self.driver.close()
        self.camera.close()

    # ------------------------------------------------------------------ helpers

    def _observe(self, reading: RobotReading) -> tuple[dict[str, np.ndarray], bool]:
        image = self._frame_for(reading)
        if image.shape != (self.image_size, self.image_size, 3):
            raise ValueError(f"the camera gave a {image.shape} frame, the env needs ({self.image_size},) * 2 + (3,)")
        observation = {
            "image": image,
            "joints": reading.joints.astype(np.float32),
            "torques": reading.external_torques.astype(np.float32),
            "prev_action": self._prev_action.copy(),
        }
        if self._scorer is not None:
            seen, confidence = self._scorer.judge(image, reading)
        else:
            seen, confidence = self.success_detector(image, reading), 1.0
        self._streak_confidence = min(self._streak_confidence, confidence) if self._seen_success else confidence
        self._seen_success = self._seen_success + 1 if seen else 0
        return observation, self._seen_success >= self.success_frames

    def _frame_for(self, reading: RobotReading) -> np.ndarray:
        """The camera's frame to pair with ``reading``: read again while it is more than :data:`MAX_FRAME_AGE`
        older than the state (where both are stamped; a camera without a clock is taken as it comes).

        Raises:
            CameraFault: still stale after :data:`FRAME_READS` reads.
        """
        age = 0.0
        for _ in range(FRAME_READS):
            image = self.camera.frame()
            frame_time = self.camera.frame_time
            if reading.time is None or frame_time is None:
                self._frame_age = None
                return image
            self._frame_age = age = reading.time - frame_time
            if age <= MAX_FRAME_AGE:
                return image
        raise CameraFault(
            f"the camera's frames are {1000 * age:.0f} ms older than the arm's state after "
            f"{FRAME_READS} reads (at most {1000 * MAX_FRAME_AGE:.0f} ms allowed): is it streaming at 30 "
            "frames/s, on USB 3, and is nothing else reading it?"
        )

    def _info(
        self,
        reading: RobotReading,
        success: bool,
        stop: Violation | None,
        fault: str | None,
        review: str | None = None,
        image: np.ndarray | None = None,
        called: bool = False,
    ) -> dict[str, Any]:
        """The step's info (the class docstring's table); ``called``: the detector called success this step
        (before any review)."""
        if success:
            ended_by: str | None = "success"
        elif stop is not None:
            ended_by = stop.ending
        elif fault is not None:
            ended_by = "reflex"
        else:
            ended_by = "overruled" if review == "overruled" else None
        info: dict[str, Any] = {
            "relative_pose": self.target.relative_to(reading.ee_pose),
            "is_success": success,
            "safety_stop": None if stop is None else stop.message,
            "robot_fault": fault,
            "ended_by": ended_by,
            "reward_success": self.success_reward if success else 0.0,
            "review": review,
            "frame_age_ms": None if self._frame_age is None else round(1000 * self._frame_age, 1),
        }
        if review is not None:
            info["review_image"] = image
        if called and self._scorer is not None:
            info["call_confidence"] = self._streak_confidence
        return info

    def _retract(self, reading: RobotReading) -> RobotReading:
        """Lifts the end-effector straight up by the retract height (skipped when IK finds no way)."""
        height = self.safety.limits.retract_height
        if height == 0:
            return reading
        lifted = reading.ee_pose.copy()
        lifted[2, 3] += height
        result = self.kinematics.inverse(lifted, q_init=reading.joints, q_rest=reading.joints)
        return self.driver.move_to_joints(result.qpos) if result.converged() else reading

    def _draw_start(self, current: np.ndarray) -> np.ndarray:
        """Joint angles of a random start pose around the target (the class docstring's draw)."""
        rng = self.np_random
        target = self.target.pose
        limits = self.kinematics.joint_limits
        low, high = np.asarray(self.safety.limits.workspace_low), np.asarray(self.safety.limits.workspace_high)
        for _ in range(self._MAX_RESET_DRAWS):
            rest = self.target.joints + rng.uniform(-0.3, 0.3, ARM_DOF)
            start = draw_approach(rng, target, self.start_distance_range, self.start_tilt_max, self.start_yaw_range)
            if np.any(start[:3, 3] < low) or np.any(start[:3, 3] > high):
                continue
            result = self.kinematics.inverse(start, q_init=rest, q_rest=rest)
            inside = np.all(result.qpos > limits[:, 0] + 0.05) and np.all(result.qpos < limits[:, 1] - 0.05)
            if result.converged() and inside:
                return result.qpos
        raise RuntimeError(
            f"no start pose within the joint limits and the workspace box in {self._MAX_RESET_DRAWS} draws from "
            f"{current.round(2).tolist()}: teach the target nearer the workspace's centre or widen the box"
        )
