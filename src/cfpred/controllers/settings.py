"""The offline controllers' names and settings: light on purpose (no MuJoCo), so that the collection config
and the command line read them without building a controller."""

from __future__ import annotations

import dataclasses
from typing import Literal

ControllerName = Literal["pbvs", "random", "pbvs_then_random"]
CONTROLLER_NAMES: tuple[ControllerName, ...] = ("pbvs", "random", "pbvs_then_random")


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    """The settings of the offline controllers: the one source of the values that collection
    (``CollectionConfig``) and ``cfpred rollout`` use.

    Attributes:
        pbvs_noise_std: Action noise of PBVS (normalised units), for diverse data. Measured on 30 seeded
            episodes (default scene), PBVS succeeds 83 % of the time at 0.02, 23 % at 0.03 and never at the
            demon's 0.05 (the failures rest on the chamfer's foot 1 to 1.5 mm off the axis, more than the
            0.75 mm the clearance allows), so 0.02 keeps insertions in the data.
        random_redraw_probability: Per-step probability that the random controller draws a fresh action.
        random_perturbation_std: Per-step perturbation of the random controller's held action.
        random_max_action: Half-width of the random controller's action box. Measured over 20 seeded
            episodes of 100 steps: at 1.0 the arm swings a median 42 cm from the target and the hole is in
            the wrist camera's view 24 % of the time (the slot pose, hence the cumulant, is then unknowable
            from the image); at 0.2 the median is 14 cm (90 % within 24 cm) and the hole is in view 80 %.
        handover_steps: Inclusive range of the step at which PBVS hands over to the random controller in
            ``pbvs_then_random`` (a uniform draw per episode).
    """

    pbvs_noise_std: float = 0.02
    random_redraw_probability: float = 0.1
    random_perturbation_std: float = 0.05
    random_max_action: float = 0.2
    handover_steps: tuple[int, int] = (10, 40)
