"""The settings of offline GVF learning: light on purpose (no torch), so that the command line reads its
defaults from here."""

from __future__ import annotations

import dataclasses
from typing import Literal

from cfpred.devices import DEFAULT_DEVICE, check_device_name

EVAL_STATES = 100
"""States ``cfpred eval-gvf`` scores by default (held-out dataset states or a policy's)."""
EVAL_ROLLOUTS = 16
"""Monte-Carlo demon rollouts per state of the GVF evaluation by default."""
EVAL_HORIZON = 100
"""Steps per Monte-Carlo rollout of the GVF evaluation by default."""

Correction = Literal["ir", "is", "none"]
CORRECTIONS: tuple[Correction, ...] = ("ir", "is", "none")
Behaviour = Literal["estimated", "recorded"]
BEHAVIOURS: tuple[Behaviour, ...] = ("estimated", "recorded")


@dataclasses.dataclass(frozen=True)
class GVFTrainConfig:
    """Hyper-parameters of offline GVF learning (saved in the model directory).

    Attributes:
        steps: Gradient steps (each: one discriminator and one GVF update). On the default 400-run dataset
            held-out accuracy stops improving after about 5k steps (training loss keeps falling: over-fitting).
        batch_size: Minibatch size of both updates.
        learning_rate: Adam step size of the GVF.
        discriminator_learning_rate: Adam step size of the discriminator.
        correction: Off-policy correction: ``ir`` (importance resampling, the paper's Algorithm 1), ``is``
            (importance-weighted TD) or ``none``.
        behaviour: Where the behaviour density mu in rho = tau / mu comes from: ``estimated`` by the
            discriminator (the paper's Eq. 8, for data of an unknown controller) or ``recorded``, the
            log-density each simulated controller stored with its action (a diagnosis: it measures what the
            discriminator's error costs; a robot's data, an operator's actions among them, has none).
        rho_clip: Upper bound of each transition's self-normalised rho, as Retrace's and V-trace's truncation
            min(c, rho) (Munos et al. 2016, Espeholt et al. 2018): variance traded for a bias towards the
            behaviour's values; 0 leaves rho unbounded (the paper's Algorithm 1).
        target_update_rate: Polyak coefficient of the target network per step (1.0 copies it every step).
        discriminator_warmup_steps: Steps of discriminator training before rho is used.
        rho_refresh_interval: Steps between recomputing rho for all transitions.
        max_logit: Clamp of the discriminator's logit (bounds log(mu_hat / eta)).
        max_rho_bar: Cap of the minibatch-average rho_bar in the ``ir`` update.
        image_shift: Pixels of random-shift augmentation of the TD update's images (DrQ's pad, 4 on 84-pixel
            images; ``cfpred.gvf.augmentation``), drawn independently for s and s'; 0 turns it off.
        hidden_size: Width of the fully connected layers.
        layer_norm: Layer normalisation after each hidden layer of the prediction head, as in RLPD's critics
            (Ball et al. 2023), where it bounds the values a network extrapolates to where no data lies.
        separate_networks: One network per gamma instead of one for all.
        read_joints: Whether the networks read the joint angles beside the image and the previous action (the
            paper's phi(I_t, J_t, a_{t-1})). With the slot fixed in the data the joints alone determine the
            pose cumulant: on the protocol's data psi followed a slot moved 1 cm by 0.19 of the move with them
            and by 0.92 without them (one GVF each), which must read the pose from the image (``cfpred experiment
            slot-following``, docs/real_robot.md).
        holdout_fraction: Fraction of episodes (the last ones) kept out of training for evaluation.
        checkpoint_interval: Steps between checkpoints (resume points).
        log_interval: Steps between TensorBoard scalars.
        seed: Seed of initialisation and of every draw.
        device: Where the networks and the training data live: ``cpu``, ``cuda`` or ``cuda:N``
            (``cfpred.devices``); a GPU gives the same training in other floating-point rounding.
    """

    steps: int = 10_000
    batch_size: int = 128
    learning_rate: float = 3e-4
    discriminator_learning_rate: float = 3e-4
    correction: Correction = "ir"
    behaviour: Behaviour = "estimated"
    rho_clip: float = 0.0
    target_update_rate: float = 0.005
    discriminator_warmup_steps: int = 1_000
    rho_refresh_interval: int = 2_000
    max_logit: float = 20.0
    max_rho_bar: float = 10.0
    image_shift: int = 0
    hidden_size: int = 256
    layer_norm: bool = False
    separate_networks: bool = False
    read_joints: bool = True
    holdout_fraction: float = 0.1
    checkpoint_interval: int = 1_000
    log_interval: int = 100
    seed: int = 0
    device: str = DEFAULT_DEVICE

    def __post_init__(self) -> None:
        check_device_name(self.device)
        if self.correction not in CORRECTIONS:
            raise ValueError(f"correction must be one of {CORRECTIONS}, got {self.correction!r}")
        if self.behaviour not in BEHAVIOURS:
            raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {self.behaviour!r}")
        if not self.rho_clip >= 0:
            raise ValueError(f"rho_clip must be >= 0 (0 leaves rho unbounded), got {self.rho_clip}")
        for name in ("steps", "batch_size", "rho_refresh_interval", "checkpoint_interval", "log_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.image_shift < 0:
            raise ValueError(f"image_shift must be >= 0 (0 turns the augmentation off), got {self.image_shift}")
        if not 0 < self.target_update_rate <= 1:
            raise ValueError(f"target_update_rate must be in (0, 1], got {self.target_update_rate}")
        if not 0 <= self.holdout_fraction < 1:
            raise ValueError(f"holdout_fraction must be in [0, 1), got {self.holdout_fraction}")
