"""SAC on the true relative pose instead of psi: separates control and reward from perception.

The state is [relative_pose / (0.1 m, 0.3 rad), F / torque limits] (13-D) from the simulator, the reward is
the same :class:`~cfpred.rl.wrappers.AuxiliaryRewardWrapper` with the true pose in place of psi, and SAC (SBX)
has the settings of ``PolicyTrainConfig``. If this does not learn, no GVF will; if it does, the gap to
``benchmarks/learning.py`` is what perception costs. No image is rendered, so it runs about 1.3x faster.

Usage: python benchmarks/oracle_state.py [--steps 80000] [--seed 0] [--alpha-offset 1] [--chamfer 0.005]
    [--target-entropy -7]
Prints the success rate of the last 100 training episodes every 10k steps (about 9 minutes per 80k steps
on one core).
"""

from __future__ import annotations

import argparse
import collections
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from cfpred.bench.table import format_table
from cfpred.envs import MAX_EPISODE_STEPS
from cfpred.envs.peg_in_hole import PegInHoleEnv
from cfpred.rl.agents import build_agent
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.train import SUCCESS_WINDOW
from cfpred.rl.wrappers import AuxiliaryRewardWrapper, InfoStateWrapper, ScaledActionWrapper
from cfpred.sim.robot import JOINT_TORQUE_LIMITS
from cfpred.sim.scene import SceneConfig
from cfpred.threads import use_available_cores

POSE_SCALE = np.array([0.1, 0.1, 0.1, 0.3, 0.3, 0.3], np.float32)


class TruePoseStateWrapper(InfoStateWrapper):
    """Observation [relative_pose / POSE_SCALE, torques / limits]; ``info["psi"]`` is the true relative pose."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(13,), dtype=np.float32)

    def state(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        """The true pose and the torques, scaled to order one."""
        info["psi"] = info["relative_pose"]
        return np.concatenate(
            [info["relative_pose"] / POSE_SCALE, observation["torques"] / JOINT_TORQUE_LIMITS]
        ).astype(np.float32)


class _SuccessLog(BaseCallback):
    def __init__(self, interval: int) -> None:
        super().__init__()
        self.interval, self.window, self.episodes, self.rows = interval, collections.deque(maxlen=SUCCESS_WINDOW), 0, []

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.window.append(bool(info["is_success"]))
                self.episodes += 1
        if self.num_timesteps % self.interval == 0:
            self.rows.append([self.num_timesteps, self.episodes, float(np.mean(self.window)) if self.window else 0.0])
            print(
                f"{self.num_timesteps} steps, {self.episodes} episodes, success rate {self.rows[-1][2]:.2f}", flush=True
            )
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=80_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--lam",
        type=float,
        default=5.0,
        help="lambda on the 6-D true pose; psi stacks it at four time scales, so its norm is about "
        "20x larger and the GVF runs' lambda (0.3) is about this in pose units",
    )
    parser.add_argument("--alpha-offset", type=float, default=PolicyTrainConfig.alpha_offset)
    parser.add_argument("--success-reward", type=float, default=PolicyTrainConfig.success_reward)
    parser.add_argument("--chamfer", type=float, default=SceneConfig.chamfer)
    parser.add_argument("--target-entropy", type=float, default=PolicyTrainConfig.target_entropy)
    args = parser.parse_args()
    use_available_cores()
    config = PolicyTrainConfig(
        gvf="",
        seed=args.seed,
        alpha_offset=args.alpha_offset,
        success_reward=args.success_reward,
        target_entropy=args.target_entropy,
    )
    env = PegInHoleEnv(observe_image=False, scene=SceneConfig(chamfer=args.chamfer))
    env = TruePoseStateWrapper(gym.wrappers.TimeLimit(env, MAX_EPISODE_STEPS))
    env = ScaledActionWrapper(
        AuxiliaryRewardWrapper(env, args.lam, config.success_reward, config.alpha_offset), config.action_scale
    )
    env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    model = build_agent(config.algo, env, config.agent_kwargs())
    print(
        f"SAC on the true relative pose: alpha_offset {args.alpha_offset}, success reward {args.success_reward}, "
        f"chamfer {args.chamfer} m, lambda {args.lam}, target entropy {model.target_entropy}, seed {args.seed}"
    )
    log = _SuccessLog(10_000)
    model.learn(args.steps, callback=log)
    print(format_table(["step", "episodes", "success rate (last 100)"], log.rows))


if __name__ == "__main__":
    main()
