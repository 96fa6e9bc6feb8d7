"""The MuJoCo scene behind the robot and camera interfaces, so that the real-robot path runs here.

:class:`SimulatedPanda` is a :class:`~cfpred.robot.driver.RobotDriver` on a
:class:`~cfpred.sim.world.PegInHoleWorld`: the same physics as the simulator's env, seen only through what
a Franka reports (joints, joint velocities, a torque estimate with optional noise and bias, the
end-effector pose) and commanded only as a Franka is (joint velocities per period, joint moves for resets).
A reflex stops it when an external torque exceeds Franka's torque limits, as libfranka's would.
:class:`SimulatedCamera` renders its wrist camera. The world itself (where the slot stands, how the peg
sits in the hand) is set by whoever plays the experimenter, through ``driver.world``; the real-robot env
never reads it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from cfpred.robot.driver import RobotFault, RobotReading
from cfpred.sim.robot import JOINT_TORQUE_LIMITS
from cfpred.sim.world import CONTROL_DT, PegInHoleWorld

RESET_JOINT_SPEED = 0.5
"""rad/s of the slowest-finishing joint during a reset move: the robot time a move costs (s = distance / it)."""


@dataclasses.dataclass(frozen=True)
class TorqueNoise:
    """How a real ``tau_ext`` estimate departs from the true contact torques.

    Franka estimates external torques from motor currents and a dynamics model, so its estimate has noise
    and a configuration-dependent bias of about a newton-metre even in free motion.

    Attributes:
        std: Standard deviation of white noise per joint (Nm).
        bias: Constant offset per joint (Nm), 7 values or one for all.
    """

    std: float = 0.0
    bias: tuple[float, ...] = (0.0,)

    def __post_init__(self) -> None:
        bias = np.asarray(self.bias, dtype=np.float64)
        if not (np.isfinite(self.std) and self.std >= 0):
            raise ValueError(f"torque noise std must be a non-negative number (Nm), got {self.std!r}")
        if bias.shape not in ((1,), (7,)) or not np.all(np.isfinite(bias)):
            raise ValueError(f"torque bias must be one or 7 finite numbers (Nm), got {self.bias!r}")

    @property
    def enabled(self) -> bool:
        """Whether the estimate differs from the truth."""
        return self.std > 0 or bool(np.any(np.asarray(self.bias) != 0))


class SimulatedPanda:
    """A :class:`~cfpred.robot.driver.RobotDriver` on the MuJoCo scene.

    Args:
        world: The scene; its layout must be set before the first command.
        torque_noise: Noise and bias of the torque estimate (none by default).
        seed: Seed of the noise's generator.
        reflex_torques: External torques (Nm) that trigger a reflex stop (Franka's joint torque limits).
    """

    def __init__(
        self,
        world: PegInHoleWorld,
        torque_noise: TorqueNoise = TorqueNoise(),
        seed: int = 0,
        reflex_torques: np.ndarray = JOINT_TORQUE_LIMITS,
    ) -> None:
        self.world = world
        self.torque_noise = torque_noise
        self._rng = np.random.default_rng(seed)
        self._reflex_torques = np.asarray(reflex_torques, dtype=np.float64)
        self._faulted = False
        self.elapsed = 0.0
        """Robot time spent so far (s): control periods and reset moves."""

    @property
    def control_period(self) -> float:
        """The control period: 1/30 s."""
        return CONTROL_DT

    def read(self) -> RobotReading:
        """The arm's state, with the torque estimate's noise and bias."""
        world = self.world
        torques = world.arm.external_torques()
        if self.torque_noise.enabled:
            torques = torques + np.asarray(self.torque_noise.bias) + self._rng.normal(0.0, self.torque_noise.std, 7)
        return RobotReading(
            joints=world.arm.joint_positions,
            joint_velocities=world.data.qvel[world.arm.dof_index].copy(),
            external_torques=torques,
            ee_pose=world.ee_transform(),
            time=self.elapsed,
        )

    def command_joint_velocities(self, velocities: np.ndarray) -> RobotReading:
        """One period of physics at ``velocities``; a reflex (a torque over the limits) raises RobotFault."""
        if self._faulted:
            raise RobotFault("the robot is in reflex mode: call recover() first")
        stable = self.world.step(np.asarray(velocities, dtype=np.float64))
        self.elapsed += CONTROL_DT
        if not stable:
            self._faulted = True
            raise RobotFault("the simulated physics diverged (MuJoCo reset its state): recover() and reset")
        true_torques = self.world.arm.external_torques()
        if np.any(np.abs(true_torques) > self._reflex_torques):
            self._faulted = True
            self.world.step(np.zeros(7))
            raise RobotFault(f"reflex: external torques {np.round(true_torques, 1).tolist()} Nm exceed the limits")
        return self.read()

    def move_to_joints(self, joints: np.ndarray) -> RobotReading:
        """Places the arm at ``joints`` at rest, counting the move's robot time at :data:`RESET_JOINT_SPEED`."""
        if self._faulted:
            raise RobotFault("the robot is in reflex mode: call recover() first")
        joints = np.asarray(joints, dtype=np.float64)
        self.elapsed += float(np.max(np.abs(joints - self.world.arm.joint_positions))) / RESET_JOINT_SPEED
        self.world.place_arm(joints)
        return self.read()

    def stop(self) -> RobotReading:
        """One period commanding zero velocity."""
        self.world.step(np.zeros(7))
        self.elapsed += CONTROL_DT
        return self.read()

    def recover(self) -> bool:
        """Clears a reflex; always possible in simulation."""
        self._faulted = False
        return True

    def close(self) -> None:
        """Releases the world's renderers."""
        self.world.close()


class SimulatedCamera:
    """The world's wrist camera as a :class:`~cfpred.robot.driver.Camera`.

    Args:
        world: The scene it renders.
        clock: The arm's clock (its driver's robot time), which stamps each frame: a render shows the state
            of that instant. None leaves frames unstamped.
    """

    def __init__(self, world: PegInHoleWorld, clock: Callable[[], float] | None = None) -> None:
        self.world = world
        self._clock = clock
        self.frame_time: float | None = None

    def frame(self) -> np.ndarray:
        """The wrist camera's current image."""
        self.frame_time = None if self._clock is None else self._clock()
        return self.world.eye_image()

    def close(self) -> None:
        """Releases the renderer."""
        self.world.close()
