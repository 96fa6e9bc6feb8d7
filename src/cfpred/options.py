"""Command-line options that several commands share: options whose defaults are a config's fields, and the
offline collection's options (``cfpred collect`` and ``cfpred robot collect``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click

from cfpred.data.config import CollectionConfig

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


def config_default(config: type[DataclassInstance], name: str) -> Any:
    """The default of field ``name`` of the config dataclass ``config``: the one place it is written."""
    return {field.name: field for field in dataclasses.fields(config)}[name].default


def config_option(
    flag: str, config: type[DataclassInstance], name: str, kind: Any, help: str | None = None
) -> Callable[[Any], Any]:
    """The option ``flag`` of field ``name`` of ``config``: its default is the field's, shown in ``--help``."""
    return click.option(flag, type=kind, default=config_default(config, name), show_default=True, help=help)


_COLLECTION_OPTIONS = (
    config_option("--runs", CollectionConfig, "runs", click.IntRange(min=1), "Episodes (100 steps at most)."),
    config_option(
        "--pbvs-fraction",
        CollectionConfig,
        "pbvs_fraction",
        click.FloatRange(0.0, 1.0),
        "Fraction of runs driven by PBVS alone.",
    ),
    config_option(
        "--handover-fraction",
        CollectionConfig,
        "handover_fraction",
        click.FloatRange(0.0, 1.0),
        "Fraction of runs in which PBVS hands over to the random controller after 10 to 40 steps.",
    ),
    config_option(
        "--transitions-per-controller",
        CollectionConfig,
        "transitions_per_controller",
        click.IntRange(min=0),
        "Collect PBVS and random runs until each has this many transitions (the paper: 20000), not --runs.",
    ),
    config_option("--seed", CollectionConfig, "seed", click.IntRange(min=0), "Episode i uses seed + i."),
    config_option("--image-size", CollectionConfig, "image_size", click.IntRange(16, 256)),
)


def collection_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """Adds the collection's options (:func:`collection_config` reads them back)."""
    for option in reversed(_COLLECTION_OPTIONS):
        command = option(command)
    return command


def collection_config(context: click.Context, randomize_slot: bool, **values: Any) -> CollectionConfig:
    """The :class:`CollectionConfig` of a command's :func:`collection_options` ``values``.

    Raises:
        click.UsageError: both ``--runs`` and ``--transitions-per-controller``, or a value the config refuses.
    """
    given = context.get_parameter_source("runs") is not click.core.ParameterSource.DEFAULT
    if values["transitions_per_controller"] and given:
        raise click.UsageError("give --runs or --transitions-per-controller, not both")
    try:
        return CollectionConfig(**values, randomize_slot=randomize_slot)
    except ValueError as error:
        raise click.UsageError(str(error)) from error


def monte_carlo_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """Adds the Monte-Carlo evaluation's ``--states``, ``--rollouts``, ``--horizon`` and ``--seed`` (their
    defaults from :mod:`cfpred.gvf.config`), shared by ``eval-gvf`` and ``experiment psi-diagnosis``."""
    from cfpred.gvf.config import EVAL_HORIZON, EVAL_ROLLOUTS, EVAL_STATES

    options = (
        click.option("--states", type=click.IntRange(min=2), default=EVAL_STATES, show_default=True),
        click.option("--rollouts", type=click.IntRange(min=1), default=EVAL_ROLLOUTS, show_default=True),
        click.option("--horizon", type=click.IntRange(min=1), default=EVAL_HORIZON, show_default=True),
        click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True),
    )
    for option in reversed(options):
        command = option(command)
    return command


def torque_thresholds(text: str | None) -> tuple[float, ...] | None:
    """``--torque-thresholds``: 7 comma-separated Nm values, or None when the option is not given.

    Raises:
        click.BadParameter: not 7 positive numbers.
    """
    if text is None:
        return None
    from cfpred.robot.safety import SafetyLimits  # its check, once

    try:
        return SafetyLimits.with_torque_thresholds([float(value) for value in text.split(",")]).torque_thresholds
    except ValueError:
        raise click.BadParameter(
            f"--torque-thresholds takes 7 positive Nm values, as in 40,40,36,36,16,14,12; got {text!r}"
        ) from None


def psi_gammas(text: str | None) -> tuple[float, ...] | None:
    """``--psi-gammas``: comma-separated discounts of the GVF whose predictions the psi state keeps, or None
    (all of them) when the option is not given.

    Raises:
        click.BadParameter: not a list of numbers.
    """
    if text is None:
        return None
    try:
        return tuple(float(value) for value in text.split(","))
    except ValueError:
        raise click.BadParameter(
            f"--psi-gammas takes comma-separated discounts, as in 0,0.5,0.9; got {text!r}"
        ) from None


PSI_GAMMAS_HELP = (
    "Keep only these discounts' predictions in the psi state, comma-separated (e.g. 0,0.5,0.9; default: all "
    "of the GVF's); the auxiliary reward still reads all of psi."
)
"""The help of every ``--psi-gammas``."""


TORQUE_THRESHOLDS_HELP = (
    "The safety monitor's stop thresholds on the external joint torques: 7 Nm values (default: libfranka's "
    "example thresholds, 20,20,18,18,16,14,12; `cfpred robot safety-study` measures what they cost PBVS)."
)
"""The help of every ``--torque-thresholds``."""
