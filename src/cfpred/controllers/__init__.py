"""Controllers that drive the peg-in-hole env: PBVS toward the taught target, random actions, and a handover."""

from __future__ import annotations

from typing import Literal

from cfpred.controllers.base import Controller
from cfpred.controllers.distributions import BoxActionDistribution
from cfpred.controllers.handover import HandoverController
from cfpred.controllers.pbvs import PBVSController
from cfpred.controllers.random import RandomController

ControllerName = Literal["pbvs", "random"]
CONTROLLER_NAMES: tuple[ControllerName, ...] = ("pbvs", "random")


def make_controller(name: ControllerName, max_joint_velocity: float = 1.0, seed: int | None = None) -> Controller:
    """Builds a controller by name with its default settings."""
    if name == "pbvs":
        return PBVSController(max_joint_velocity=max_joint_velocity, seed=seed)
    if name == "random":
        return RandomController(seed=seed)
    raise ValueError(f"unknown controller {name!r}; choose one of {CONTROLLER_NAMES}")


__all__ = [
    "CONTROLLER_NAMES",
    "BoxActionDistribution",
    "Controller",
    "ControllerName",
    "HandoverController",
    "PBVSController",
    "RandomController",
    "make_controller",
]
