"""Command-line options that several commands share: options whose defaults are a config's fields, and the
offline collection's options (``cfpred collect`` and ``cfpred robot collect``)."""

from __future__ import annotations

import dataclasses
import inspect
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click

from cfpred.data.config import CollectionConfig

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


def _field(config: type[DataclassInstance], name: str) -> dataclasses.Field[Any]:
    return {field.name: field for field in dataclasses.fields(config)}[name]


def config_default(config: type[DataclassInstance], name: str) -> Any:
    """The default of field ``name`` of the config dataclass ``config``: the one place it is written."""
    field = _field(config, name)
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    raise KeyError(f"{config.__name__}.{name} has no default")


_MARKUP = re.compile(r":(?:data|class|func|meth|mod|attr):`~?([\w.]+)`")
"""A Sphinx cross-reference, of which ``--help`` shows the name alone."""
_SENTENCE_END = re.compile(r"(?<=[a-z0-9)%]\.) (?=[A-Z(])")


def field_help(config: type[DataclassInstance], name: str) -> str:
    """The first sentence of field ``name``'s entry in the config's ``Attributes:`` docstring section, as
    plain text: the one place a setting is explained, for its option's ``--help`` too (the rest of the entry,
    the why, stays in the docstring).

    Raises:
        KeyError: the docstring does not explain the field.
    """
    lines = (inspect.getdoc(config) or "").splitlines()
    if "Attributes:" not in lines:
        raise KeyError(f"{config.__name__}'s docstring has no Attributes section")
    entry: list[str] | None = None
    for line in lines[lines.index("Attributes:") + 1 :]:
        if line.startswith(f"    {name}: "):
            entry = [line.split(": ", 1)[1]]
        elif entry is not None and line.startswith("        "):
            entry.append(line.strip())
        elif entry is not None or not line.startswith("    "):
            break
    if entry is None:
        raise KeyError(f"{config.__name__}'s docstring does not explain {name!r}")
    text = _MARKUP.sub(lambda match: match.group(1).rsplit(".", 1)[-1], " ".join(entry)).replace("``", "")
    return _SENTENCE_END.split(text, maxsplit=1)[0]


def config_option(
    flag: str, config: type[DataclassInstance], name: str, kind: Any = None, **settings: Any
) -> Callable[[Any], Any]:
    """The option ``flag`` of field ``name`` of ``config``, passed on as ``name``: its default is the field's
    (shown in ``--help``) and its help the field's docstring entry (:func:`field_help`); ``kind`` is its
    click type (``bool``: a flag, ``--on/--off`` for both spellings). ``settings`` adds to (or replaces) what
    click is given."""
    default = config_default(config, name)
    given: dict[str, Any] = {
        "default": default,
        "show_default": default is not None and default is not False and default not in ((), ""),
        "help": field_help(config, name),
    }
    if kind is bool:
        given["is_flag"] = True
    else:
        given["type"] = kind
    return click.option(flag, name, **{**given, **settings})


class NumberList(click.ParamType):
    """Comma-separated numbers, as a tuple (``"64,64"``; an empty text is the empty tuple), each list
    checked by ``check`` (which raises ``ValueError``) when one is given; ``what`` and ``example`` say what
    the option takes when a value is refused."""

    def __init__(
        self,
        number: type[int | float],
        what: str,
        example: str,
        check: Callable[[tuple[Any, ...]], Any] | None = None,
    ) -> None:
        self.number, self.what, self.example, self.check = number, what, example, check
        self.name = f"{number.__name__}s"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        if value is None or isinstance(value, tuple):
            return value
        try:
            numbers = tuple(self.number(part) for part in str(value).split(",") if part.strip())
            if self.check is not None:
                self.check(numbers)
        except ValueError as error:
            reason = f" ({error})" if self.check is not None and str(error) else ""
            self.fail(f"takes {self.what}, as in {self.example}; got {value!r}{reason}", param, ctx)
        return numbers


ROBOT_HOST_VARIABLE = "CFPRED_ROBOT_IP"
"""The environment variable that names the Franka's FCI address for every ``--host``."""


def host_option(command: Callable[..., Any]) -> Callable[..., Any]:
    """``--host`` (``robot_host``): the Franka's address, as ``PolicyTrainConfig`` has it, or $CFPRED_ROBOT_IP."""
    from cfpred.rl.config import PolicyTrainConfig

    option = config_option("--host", PolicyTrainConfig, "robot_host", str, envvar=ROBOT_HOST_VARIABLE, show_envvar=True)
    return option(command)


def camera_option(command: Callable[..., Any]) -> Callable[..., Any]:
    """``--camera``: the Franka's wrist camera, as ``PolicyTrainConfig`` has it."""
    from cfpred.rl.config import PolicyTrainConfig

    return config_option("--camera", PolicyTrainConfig, "camera", str)(command)


def _check_torque_thresholds(values: tuple[float, ...]) -> None:
    from cfpred.robot.safety import SafetyLimits  # its check, once: 7 positive finite Nm values

    SafetyLimits.with_torque_thresholds(values)


TORQUE_THRESHOLDS = NumberList(float, "7 positive Nm values", "40,40,36,36,16,14,12", _check_torque_thresholds)
"""The type of every ``--torque-thresholds``: 7 positive Nm values."""
DISCOUNTS = NumberList(float, "comma-separated discounts", "0,0.5,0.9")
"""The type of ``--psi-gammas``."""
LAYER_SIZES = NumberList(int, "comma-separated layer sizes (none: a linear policy)", "64,64")
"""The type of ``--hidden``."""


_COLLECTION_OPTIONS = (
    config_option("--runs", CollectionConfig, "runs", click.IntRange(min=1)),
    config_option("--pbvs-fraction", CollectionConfig, "pbvs_fraction", click.FloatRange(0.0, 1.0)),
    config_option("--handover-fraction", CollectionConfig, "handover_fraction", click.FloatRange(0.0, 1.0)),
    config_option(
        "--transitions-per-controller", CollectionConfig, "transitions_per_controller", click.IntRange(min=0)
    ),
    config_option("--seed", CollectionConfig, "seed", click.IntRange(min=0)),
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
