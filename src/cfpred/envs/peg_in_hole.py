"""Gymnasium environment: a Franka Panda inserts a grasped peg into a slot, seen from its wrist camera."""

from __future__ import annotations

import warnings
from typing import Any, Literal

import gymnasium as gym
import mujoco
import numpy as np

from cfpred.envs.interface import action_space, clipped_action, draw_approach, observation_space
from cfpred.sim import transforms
from cfpred.sim.kinematics import ARM_DOF, site_transform, solve_ik
from cfpred.sim.robot import JOINT_VELOCITY_LIMITS
from cfpred.sim.scene import SceneConfig
from cfpred.sim.world import EpisodeLayout, PegInHoleWorld
from cfpred.task import (
    GRASP_OFFSET_RANGE,
    GRASP_TILT_RANGE,
    IMAGE_SIZE,
    SLOT_X_RANGE,
    SLOT_Y_RANGE,
    SLOT_YAW_RANGE,
    SUCCESS_DEPTH,
    SUCCESS_TILT,
)

MAX_IMAGE_SIZE = 256
"""Largest image side: the paper's 3 x 256 x 256 input."""


def _check_range(name: str, value: tuple[float, float], lower: float = -np.inf, upper: float = np.inf) -> None:
    low, high = value
    if not (np.isfinite(low) and np.isfinite(high) and lower <= low <= high <= upper):
        raise ValueError(f"{name} must be a finite (low, high) with {lower} <= low <= high <= {upper}, got {value!r}")


class PegInHoleEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """Franka Panda peg-in-hole with an eye-in-hand camera and joint-velocity actions at 30 Hz.

    A simulated version of the task of Jin et al., "Offline Learning of Counterfactual Predictions for
    Real-World Robotic Reinforcement Learning" (ICRA 2022): the hand holds a square peg at a grasp that
    changes every episode and must insert it into a slot block whose pose on the table also changes.
    Only success is rewarded.

    ## Action Space

    ``Box(-1, 1, (7,), float32)``: joint velocities normalised by ``max_joint_velocity`` (capped per joint
    at Franka's limits, 2.175 rad/s for joints 1-4 and 2.61 rad/s for 5-7). Out-of-range values are
    clipped; a wrong shape or a non-finite value raises ``ValueError`` and leaves the simulation as it was.
    Each action is held for one control period of 1/30 s, during which a joint-velocity servo with gravity
    compensation and Franka's torque limits (87 Nm joints 1-4, 12 Nm joints 5-7) tracks it at the physics
    rate (600 Hz by default), so the arm complies on contact.

    ## Observation Space

    A ``Dict``:

    | key | shape | dtype | meaning |
    |-----|-------|-------|---------|
    | image | (image_size, image_size, 3) | uint8 | eye-in-hand RGB image (absent if observe_image=False) |
    | joints | (7,) | float32 | joint angles (rad) |
    | torques | (7,) | float32 | external joint torques from contact (Nm), the analogue of Franka's tau_ext |
    | prev_action | (7,) | float32 | the previous (clipped) action, zero after reset |

    ## Info

    | key | meaning |
    |-----|---------|
    | relative_pose | (6,) pose of the target relative to the end-effector: position (m), rotation vector (rad) |
    | is_success | whether the peg is inserted to ``success_depth`` and aligned |
    | insertion_depth | depth of the peg tip below the hole entrance along the hole axis (m, negative above) |
    | lateral_error | distance of the peg tip from the hole axis (m) |
    | tilt_error | angle between peg axis and hole axis (rad) |
    | contact | whether any part of the robot or peg touches the table or slot |
    | peg_contact | whether the peg touches the table or slot |
    | penetration | deepest contact penetration (m, 0 when none) |
    | reward_success | the success term of the reward |
    | physics_unstable | (steps only) the integration diverged and MuJoCo reset the state: the step is truncated |

    The *target* is the end-effector pose at which the peg, as grasped, stands aligned at the hole
    entrance: it moves with the grasp and the slot. ``relative_pose`` is the GVF cumulant of the paper.

    ## Rewards

    ``success_reward`` (default 1) on the step that succeeds, 0 otherwise. Shaped rewards are wrappers.

    ## Starting State

    Drawn from ``self.np_random``: the slot's position and yaw on the table, the grasp (offset along the
    peg axis, tilt about the closing axis), then a peg-tip start pose ``start_distance_range`` away from the
    hole entrance, above it, tilted up to ``start_tilt_max`` and yawed within ``start_yaw_range``; the joint
    configuration reaching it comes from inverse kinematics with a randomised elbow posture. A draw is
    kept only if it is collision-free, within joint limits and shows the hole in the wrist camera.

    ## Episode End

    ``terminated`` when the peg is inserted (success). ``truncated`` by the time limit,
    ``max_episode_steps=100`` at registration (400 runs of both controllers give about 33k samples; PBVS
    runs end early in success).

    ## Version History

    The id's version (``cfpred.task.PEG_IN_HOLE_ID``) changes with the dynamics; data, GVFs and
    policies of one version do not carry over to the next.

    | id | since | change |
    |----|-------|--------|
    | ``cfpred/PegInHole-v0`` | 12cba0e | the first env: a square-edged hole, MuJoCo's default friction (1.0) |
    | ``cfpred/PegInHole-v1`` | 72f1a56 | a 5 mm 45-degree chamfer around the hole, friction 0.5 (``SceneConfig``) |

    ## Arguments

    | argument | default | meaning |
    |----------|---------|---------|
    | image_size | 84 | side of the square camera image (16 to 256) |
    | observe_image | True | include the image in the observation |
    | max_joint_velocity | 1.0 | joint velocity (rad/s) of a unit action, capped at Franka's limits |
    | success_depth | 0.02 | insertion depth counted as success (m) |
    | success_reward | 1.0 | reward on success |
    | slot_x_range | (0.45, 0.6) | slot position along x (m) |
    | slot_y_range | (-0.12, 0.12) | slot position along y (m) |
    | slot_yaw_range | (-0.3, 0.3) | slot yaw (rad) |
    | randomize_slot | True | False holds the slot at the centre of its ranges (the paper's real-world training) |
    | grasp_offset_range | (-0.01, 0.01) | peg shift along its axis (m) |
    | grasp_tilt_range | (-0.087, 0.087) | peg tilt about the closing axis (rad) |
    | start_distance_range | (0.05, 0.2) | distance of the peg tip from the hole entrance at reset (m) |
    | start_tilt_max | 0.2 | largest start tilt of the peg axis from the hole axis (rad) |
    | start_yaw_range | (-0.3, 0.3) | start yaw of the peg about the hole axis (rad) |
    | scene | SceneConfig() | geometry and physics of the scene |
    | render_mode | None | "rgb_array" renders the third-person camera |
    | render_size | (240, 320) | (height, width) of rendered frames |
    """

    # Not a ClassVar: gymnasium.Env declares it an instance attribute, and gym.make reads it from the class.
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012

    # Reset gives up after this many draws; with the default ranges about one in three is kept.
    _MAX_RESET_DRAWS = 200
    _CAMERA_VIEW_MARGIN = 0.8  # the hole entrance must lie within 80% of the half field of view.

    def __init__(
        self,
        image_size: int = IMAGE_SIZE,
        observe_image: bool = True,
        max_joint_velocity: float = 1.0,
        success_depth: float = SUCCESS_DEPTH,
        success_reward: float = 1.0,
        slot_x_range: tuple[float, float] = SLOT_X_RANGE,
        slot_y_range: tuple[float, float] = SLOT_Y_RANGE,
        slot_yaw_range: tuple[float, float] = SLOT_YAW_RANGE,
        randomize_slot: bool = True,
        grasp_offset_range: tuple[float, float] = GRASP_OFFSET_RANGE,
        grasp_tilt_range: tuple[float, float] = GRASP_TILT_RANGE,
        start_distance_range: tuple[float, float] = (0.05, 0.2),
        start_tilt_max: float = 0.2,
        start_yaw_range: tuple[float, float] = (-0.3, 0.3),
        scene: SceneConfig = SceneConfig(),
        render_mode: Literal["rgb_array"] | None = None,
        render_size: tuple[int, int] = (240, 320),
    ) -> None:
        if not isinstance(image_size, (int, np.integer)) or not 16 <= image_size <= MAX_IMAGE_SIZE:
            raise ValueError(f"image_size must be an integer in [16, {MAX_IMAGE_SIZE}], got {image_size!r}")
        if not (np.isfinite(max_joint_velocity) and max_joint_velocity > 0):
            raise ValueError(f"max_joint_velocity must be a positive number (rad/s), got {max_joint_velocity!r}")
        _check_range("slot_x_range", slot_x_range, 0.3, 0.8)
        _check_range("slot_y_range", slot_y_range, -0.4, 0.4)
        _check_range("slot_yaw_range", slot_yaw_range, -np.pi / 4, np.pi / 4)
        _check_range("grasp_offset_range", grasp_offset_range, -0.02, 0.02)
        _check_range("grasp_tilt_range", grasp_tilt_range, -0.3, 0.3)
        _check_range("start_distance_range", start_distance_range, 0.0, 0.4)
        _check_range("start_yaw_range", start_yaw_range, -np.pi / 4, np.pi / 4)
        if not 0 <= start_tilt_max <= 0.5:
            raise ValueError(f"start_tilt_max must be in [0, 0.5] rad, got {start_tilt_max!r}")
        if not 0 < success_depth <= scene.hole_depth:
            raise ValueError(f"success_depth must be in (0, hole_depth={scene.hole_depth}], got {success_depth!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.world = PegInHoleWorld(scene, int(image_size))

        self.image_size = int(image_size)
        self.observe_image = observe_image
        self.velocity_scale = np.minimum(max_joint_velocity, JOINT_VELOCITY_LIMITS)
        self.success_depth = success_depth
        self.success_reward = success_reward
        self.slot_x_range, self.slot_y_range, self.slot_yaw_range = slot_x_range, slot_y_range, slot_yaw_range
        self.randomize_slot = randomize_slot
        self.grasp_offset_range, self.grasp_tilt_range = grasp_offset_range, grasp_tilt_range
        self.start_distance_range, self.start_tilt_max = start_distance_range, start_tilt_max
        self.start_yaw_range = start_yaw_range
        self.scene = scene
        self.render_mode = render_mode
        self.render_size = render_size
        self.frame_skip = self.world.frame_skip
        self.model, self.data, self.arm = self.world.model, self.world.data, self.world.arm
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._physics_state_size = mujoco.mj_stateSize(self.model, self._state_spec)

        self._prev_action = np.zeros(ARM_DOF, dtype=np.float32)
        self.layout: EpisodeLayout | None = None
        self._ended = False  # the last step succeeded: stepping on needs a reset

        self.action_space = action_space()
        # gymnasium types Dict as Space[dict[str, Space]] (of its subspaces, not of its samples)
        self.observation_space = observation_space(self.arm.joint_limits, self.image_size, observe_image)  # type: ignore[assignment]

    # ------------------------------------------------------------------ Gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Starts an episode with a new slot pose, grasp and arm configuration (see the class docstring)."""
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        for _ in range(self._MAX_RESET_DRAWS):
            self.layout = self._draw_layout()
            self.world.apply_layout(self.layout)
            if self._draw_start_configuration():
                break
        else:
            raise RuntimeError(
                f"no valid start state in {self._MAX_RESET_DRAWS} draws: the ranges given to PegInHoleEnv "
                "(start_distance_range, start_tilt_max, slot ranges) leave no reachable, collision-free start "
                "with the hole in view"
            )
        self._prev_action = np.zeros(ARM_DOF, dtype=np.float32)
        self._ended = False
        self.arm.command_joint_velocities(np.zeros(ARM_DOF))
        mujoco.mj_forward(self.model, self.data)
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Holds the joint-velocity action for 1/30 s of physics and returns the Gymnasium 5-tuple."""
        if self.layout is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode ended (success or diverged physics): call reset() or set_state() first")
        clipped = clipped_action(action)
        stable = self.world.step(clipped * self.velocity_scale)
        self._prev_action = clipped.astype(np.float32)
        info = self._info()
        info["physics_unstable"] = not stable
        success = info["is_success"] and stable
        if not stable:
            warnings.warn(
                "the physics diverged during this step (MuJoCo reset the state): the episode is truncated and "
                "needs a reset; a smaller scene timestep or gentler actions avoid it",
                RuntimeWarning,
                stacklevel=2,
            )
        self._ended = success or not stable
        return self._observation(), info["reward_success"] if stable else 0.0, success, not stable, info

    def render(self) -> np.ndarray | None:
        """Third-person RGB frame (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        return self.world.third_person_image(self.render_size)

    def close(self) -> None:
        """Releases the renderers."""
        self.world.close()

    def relayout(self, layout: EpisodeLayout) -> None:
        """Moves the slot and re-seats the peg in the hand mid-episode, the arm where it is: the experimenter's
        hand in robustness tests (the paper's Fig. 7: a moved slot, a peg moved in the hand).

        Raises:
            RuntimeError: no episode has started.
        """
        if self.layout is None:
            raise RuntimeError("call reset() before relayout()")
        self.layout = layout
        self.world.apply_layout(layout)
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ state save / restore

    @property
    def state_size(self) -> int:
        """Length of the vector returned by :meth:`get_state`."""
        return self._physics_state_size + 3 + 4 + 3 + 4 + ARM_DOF

    def get_state(self) -> np.ndarray:
        """Everything that decides the future: physics state, slot and grasp poses, previous action.

        Layout: MuJoCo's ``mjSTATE_INTEGRATION`` vector, then slot position (3) and quaternion (4), peg
        position (3) and quaternion (4) in the hand, then the previous action (7). Float64.
        """
        physics = np.empty(self._physics_state_size)
        mujoco.mj_getState(self.model, self.data, physics, self._state_spec)
        return np.concatenate(
            [
                physics,
                self.model.body_pos[self.world.slot_body],
                self.model.body_quat[self.world.slot_body],
                self.model.body_pos[self.world.peg_body],
                self.model.body_quat[self.world.peg_body],
                self._prev_action.astype(np.float64),
            ]
        )

    def set_state(self, state: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Restores a vector from :meth:`get_state` exactly; returns the observation and info there."""
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self.state_size,):
            raise ValueError(f"state must have shape ({self.state_size},), got {state.shape}")
        if not np.all(np.isfinite(state)):
            raise ValueError("state contains non-finite values")
        n = self._physics_state_size
        if np.any(np.abs(state[n + 14 :]) > 1.0):
            raise ValueError(f"the state's previous action must lie in the action box [-1, 1], got {state[n + 14 :]}")
        self._ended = False
        mujoco.mj_setState(self.model, self.data, state[:n], self._state_spec)
        self.model.body_pos[self.world.slot_body] = state[n : n + 3]
        self.model.body_quat[self.world.slot_body] = state[n + 3 : n + 7]
        self.model.body_pos[self.world.peg_body] = state[n + 7 : n + 10]
        self.model.body_quat[self.world.peg_body] = state[n + 10 : n + 14]
        self._prev_action = state[n + 14 :].astype(np.float32)
        if self.layout is None:  # restored into a fresh env: the layout is implied by the poses
            self.layout = EpisodeLayout(state[n : n + 3].copy(), float("nan"), float("nan"), float("nan"))
        mujoco.mj_forward(self.model, self.data)
        return self._observation(), self._info()

    # ------------------------------------------------------------------ reset helpers

    def _draw_layout(self) -> EpisodeLayout:
        rng = self.np_random
        if self.randomize_slot:
            x, y = rng.uniform(*self.slot_x_range), rng.uniform(*self.slot_y_range)
            yaw = rng.uniform(*self.slot_yaw_range)
        else:
            x, y, yaw = (float(np.mean(r)) for r in (self.slot_x_range, self.slot_y_range, self.slot_yaw_range))
        return EpisodeLayout(
            slot_position=np.array([x, y, 0.0]),
            slot_yaw=float(yaw),
            grasp_offset=float(rng.uniform(*self.grasp_offset_range)),
            grasp_tilt=float(rng.uniform(*self.grasp_tilt_range)),
        )

    def _draw_start_configuration(self) -> bool:
        """Draws a peg-tip start pose near the hole and solves for the joints; False if the draw is invalid."""
        rng = self.np_random
        model, data = self.model, self.data
        rest = self.arm.ready_pose + rng.uniform(-0.3, 0.3, ARM_DOF)
        self.arm.set_joint_positions(rest)
        mujoco.mj_kinematics(model, data)
        world = self.world
        hole = site_transform(data, world.hole_site)
        tip_in_ee = transforms.invert(world.ee_transform()) @ site_transform(data, world.tip_site)

        tip_target = draw_approach(rng, hole, self.start_distance_range, self.start_tilt_max, self.start_yaw_range)
        ee_target = tip_target @ transforms.invert(tip_in_ee)

        result = solve_ik(model, data, world.ee_site, ee_target, q_init=rest, q_rest=rest)
        if not result.converged():
            return False
        limits = self.arm.joint_limits
        if np.any(result.qpos < limits[:, 0] + 0.05) or np.any(result.qpos > limits[:, 1] - 0.05):
            return False
        self.arm.set_joint_positions(result.qpos)
        mujoco.mj_forward(model, data)
        return data.ncon == 0 and world.hole_in_view(self._CAMERA_VIEW_MARGIN)

    # ------------------------------------------------------------------ observation and info

    def _observation(self) -> dict[str, np.ndarray]:
        observation = {
            "joints": self.arm.joint_positions.astype(np.float32),
            "torques": self.arm.external_torques().astype(np.float32),
            "prev_action": self._prev_action.copy(),
        }
        if self.observe_image:
            observation = {"image": self.world.eye_image(), **observation}
        return observation

    def _info(self) -> dict[str, Any]:
        info = self.world.ground_truth()
        success = self.world.is_inserted(self.success_depth, SUCCESS_TILT, info)
        return {
            "relative_pose": info.pop("relative_pose"),
            "is_success": success,
            **info,
            "reward_success": self.success_reward if success else 0.0,
        }
