"""The settings of an offline collection: light on purpose (no MuJoCo scene, no Minari), so that the
command line reads its defaults from here."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

from cfpred.controllers.settings import ControllerName, ControllerSettings
from cfpred.sim.scene import SceneConfig
from cfpred.task import IMAGE_SIZE, MAX_EPISODE_STEPS


@dataclasses.dataclass(frozen=True)
class CollectionConfig:
    """Everything that decides a collected dataset; saved in its metadata.

    Attributes:
        runs: Number of episodes (the paper: 400 runs, 40k samples).
        pbvs_fraction: Fraction of episodes driven by PBVS alone.
        handover_fraction: Fraction of episodes in which PBVS hands over to the random controller at a step
            drawn from ``handover_steps``; the rest (``1 - pbvs_fraction - handover_fraction``) are random
            alone (under a transition budget, each episode's probability of a handover: see
            ``transitions_per_controller``). The default 0 is the paper's data (PBVS and random runs). PBVS
            comes within 3 cm of the target by step 12 to 27 and within 1 cm by step 24 to 40 (10th to 90th
            percentile, the default dataset's 200 PBVS runs; an ad-hoc count), so these runs add random-action
            data around the hole, where
            an online policy goes and where neither controller alone leaves many samples (the
            README's quick-profile section measures what that does to SAC).
        handover_steps: Inclusive range of the step at which PBVS hands over (a uniform draw per episode).
        seed: Master seed: episode i resets the env with ``seed + i``; the controller order is drawn from it.
        max_steps: Step limit per episode (the env's registered limit).
        pbvs_noise_std: Action noise of PBVS (normalised units).
        random_redraw_probability: Per-step probability that the random controller draws a fresh action.
        random_perturbation_std: Per-step perturbation of the random controller's held action.
        random_max_action: Half-width of the random controller's action box.
            (The four controller settings and ``handover_steps`` default to ``ControllerSettings``'s, where
            the measurements behind them are.)
        transitions_per_controller: When > 0, collect by transition budget instead of by ``runs``: episodes of
            PBVS and of the random controller (each episode's controller a seeded draw among those with budget
            left) until each controller has exactly this many transitions, the last episode of each cut at
            its budget (a truncation). The paper: 20k PBVS and 20k random samples. With a budget ``runs``
            and ``pbvs_fraction`` are not read (``pbvs_fraction`` must keep its default), and
            ``handover_fraction`` is each episode's probability, while both budgets are open, of PBVS handing
            over to the random controller: its actions before the handover count to PBVS's budget, the rest
            to the random controller's, so each controller still chooses exactly this many actions (the
            paper's 20k + 20k), the random ones partly from around the hole.
        image_size: Side of the stored eye-in-hand images.
        randomize_slot: Whether the slot pose changes per episode.
    """

    runs: int = 400
    pbvs_fraction: float = 0.5
    handover_fraction: float = 0.0
    handover_steps: tuple[int, int] = ControllerSettings.handover_steps
    seed: int = 0
    max_steps: int = MAX_EPISODE_STEPS
    pbvs_noise_std: float = ControllerSettings.pbvs_noise_std
    random_redraw_probability: float = ControllerSettings.random_redraw_probability
    random_perturbation_std: float = ControllerSettings.random_perturbation_std
    random_max_action: float = ControllerSettings.random_max_action
    transitions_per_controller: int = 0
    image_size: int = IMAGE_SIZE
    randomize_slot: bool = True

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        if not 0.0 <= self.pbvs_fraction <= 1.0:
            raise ValueError(f"pbvs_fraction must be in [0, 1], got {self.pbvs_fraction}")
        if not 0.0 <= self.handover_fraction <= 1.0 - self.pbvs_fraction + 1e-9:  # 1e-9: float sums
            raise ValueError(
                f"handover_fraction must be in [0, 1 - pbvs_fraction] = "
                f"[0, {1.0 - self.pbvs_fraction:g}], got {self.handover_fraction}"
            )
        low, high = self.handover_steps
        if not 0 <= low <= high:
            raise ValueError(f"handover_steps must satisfy 0 <= low <= high, got {self.handover_steps}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")
        if self.transitions_per_controller < 0:
            raise ValueError(
                f"transitions_per_controller must be >= 0 (0: collect runs), got {self.transitions_per_controller}"
            )
        defaults = CollectionConfig.__dataclass_fields__
        if self.transitions_per_controller and self.pbvs_fraction != defaults["pbvs_fraction"].default:
            raise ValueError(
                "a transition budget collects PBVS and random actions in equal measure: leave pbvs_fraction at "
                f"its default {defaults['pbvs_fraction'].default}, got {self.pbvs_fraction}"
            )

    @property
    def by_transitions(self) -> bool:
        """Whether the collection runs to a transition budget per controller (else to ``runs`` episodes)."""
        return self.transitions_per_controller > 0

    def max_transitions(self) -> int:
        """An upper bound of the transitions this collection writes (every run at its step limit)."""
        return 2 * self.transitions_per_controller if self.by_transitions else self.runs * self.max_steps

    def max_bytes(self) -> int:
        """An upper bound of the bytes the collected dataset holds in memory once loaded: its images (one
        more observation than transitions per episode, hence the factor 2 at worst) and a kilobyte per
        transition for the rest (joints, torques, actions, infos, simulator states)."""
        return self.max_transitions() * 2 * (3 * self.image_size**2 + 1024)

    def controller_names(self) -> list[ControllerName]:
        """Which controller drives each of the ``runs`` episodes, in a seeded random order (without a budget)."""
        pbvs_runs = round(self.runs * self.pbvs_fraction)
        handover_runs = min(round(self.runs * self.handover_fraction), self.runs - pbvs_runs)
        random_runs = self.runs - pbvs_runs - handover_runs
        counts: dict[ControllerName, int] = {
            "pbvs": pbvs_runs,
            "random": random_runs,
            "pbvs_then_random": handover_runs,
        }
        names = [name for name, count in counts.items() for _ in range(count)]
        return [names[i] for i in np.random.default_rng(self.seed).permutation(len(names))]

    def stored_json(self) -> str:
        """What a dataset stores as its ``cfpred_collection_config``: every field, and the scene (geometry and
        physics, ``SceneConfig``) the runs were collected in."""
        return json.dumps({**dataclasses.asdict(self), "scene": dataclasses.asdict(SceneConfig())})

    def differences_from(self, stored: str) -> dict[str, tuple[Any, Any]]:
        """The fields (and ``scene``) in which a dataset's stored config (``cfpred_collection_config``) differs.

        Returns:
            ``{field: (stored value, this config's value)}``, values as JSON reads them back (tuples as
            lists); empty when the dataset was collected with this config in today's scene. A field the
            stored config lacks was added to cfpred later, so its default is what the older code did (a
            dataset from before the env's last change of dynamics is refused by its env id instead).
        """
        wanted = json.loads(self.stored_json())
        found = {**json.loads(CollectionConfig().stored_json()), **json.loads(stored)}
        return {key: (found[key], value) for key, value in wanted.items() if found[key] != value}

    def controller_settings(self) -> ControllerSettings:
        """The settings the episodes' controllers are built with."""
        return ControllerSettings(
            pbvs_noise_std=self.pbvs_noise_std,
            random_redraw_probability=self.random_redraw_probability,
            random_perturbation_std=self.random_perturbation_std,
            random_max_action=self.random_max_action,
            handover_steps=self.handover_steps,
        )

    def env_kwargs(self) -> dict[str, Any]:
        """Constructor arguments of the env the data come from."""
        return {"image_size": self.image_size, "randomize_slot": self.randomize_slot}
