"""The one controller factory: collection and ``cfpred rollout`` build their controllers here."""

from __future__ import annotations

from cfpred.controllers.base import Controller
from cfpred.controllers.handover import HandoverController
from cfpred.controllers.pbvs import PBVSController
from cfpred.controllers.random import RandomController
from cfpred.controllers.settings import CONTROLLER_NAMES, ControllerName, ControllerSettings


def make_controller(
    name: ControllerName,
    settings: ControllerSettings = ControllerSettings(),
    max_joint_velocity: float = 1.0,
    seed: int | None = None,
) -> Controller:
    """Builds the controller ``name`` with ``settings``: the one factory of collection and rollouts.

    Raises:
        ValueError: ``name`` is not one of :data:`CONTROLLER_NAMES`.
    """
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"unknown controller {name!r}; choose one of {CONTROLLER_NAMES}")

    def pbvs() -> PBVSController:
        return PBVSController(max_joint_velocity=max_joint_velocity, noise_std=settings.pbvs_noise_std, seed=seed)

    def random() -> RandomController:
        return RandomController(
            redraw_probability=settings.random_redraw_probability,
            perturbation_std=settings.random_perturbation_std,
            max_action=settings.random_max_action,
            seed=seed,
        )

    if name == "pbvs":
        return pbvs()
    if name == "random":
        return random()
    return HandoverController(pbvs(), random(), settings.handover_steps, seed=seed)
