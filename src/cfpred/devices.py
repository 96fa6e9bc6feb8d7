"""Where the learners compute: the CPU (the default, and all this project's tests and figures) or a GPU.

A device is named as torch names it: ``cpu``, ``cuda`` (the first GPU) or ``cuda:N``. The torch learners
(the GVF's, the baseline representations') move their networks and training tensors there; the policy's
learner (SBX, in JAX) makes that device JAX's default in the process that runs its gradient steps. Each
check says what is missing when the installed build has no such device: the Makefile installs CPU builds,
and docs/real_robot.md says how to install the CUDA ones.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import jax
    import torch

DEFAULT_DEVICE = "cpu"
"""The device of every learner unless told otherwise."""
_DEVICE_NAME = re.compile(r"cpu|cuda(:\d+)?")


class DeviceUnavailableError(ValueError):
    """A device was asked for that this machine or its installed builds do not have."""


def check_device_name(name: str) -> str:
    """``name`` when it names a device (``cpu``, ``cuda`` or ``cuda:N``); light (no torch), for configs.

    Raises:
        ValueError: any other name.
    """
    if not isinstance(name, str) or not _DEVICE_NAME.fullmatch(name):
        raise ValueError(f"device must be 'cpu', 'cuda' or 'cuda:N' (N a GPU's index), got {name!r}")
    return name


def _gpu_index(name: str) -> int:
    return int(name.partition(":")[2] or 0)


def torch_device(name: str) -> torch.device:
    """The torch device ``name`` names, checked to exist.

    Raises:
        DeviceUnavailableError: a GPU was asked for and this torch build has no CUDA (the Makefile installs
            the CPU build), no GPU is visible, or it has fewer GPUs than the index.
    """
    import torch

    check_device_name(name)
    if name == "cpu":
        return torch.device("cpu")
    if torch.version.cuda is None:
        raise DeviceUnavailableError(
            f"device {name!r}: the installed torch {torch.__version__} is a CPU build; install its CUDA build "
            "(docs/real_robot.md, 'The learner on a GPU') or use device 'cpu'"
        )
    count = torch.cuda.device_count()
    if _gpu_index(name) >= count:
        raise DeviceUnavailableError(
            f"device {name!r}: torch sees {count} GPU(s) on this machine (CUDA_VISIBLE_DEVICES and the driver "
            f"decide which); use 'cuda:0' to 'cuda:{max(count - 1, 0)}' or 'cpu'"
        )
    return torch.device(name)


def jax_device(name: str) -> jax.Device:
    """The JAX device ``name`` names, checked to exist.

    Raises:
        DeviceUnavailableError: a GPU was asked for and the installed jaxlib has no CUDA backend (the
            Makefile installs the CPU one) or fewer GPUs than the index.
    """
    import jax

    check_device_name(name)
    if name == "cpu":
        return jax.devices("cpu")[0]
    try:
        devices = jax.devices("gpu")
    except RuntimeError as error:
        raise DeviceUnavailableError(
            f"device {name!r}: the installed JAX {jax.__version__} has no GPU backend ({error}); install "
            "jax[cuda13] (docs/real_robot.md, 'The learner on a GPU') or use device 'cpu'"
        ) from error
    if _gpu_index(name) >= len(devices):
        raise DeviceUnavailableError(f"device {name!r}: JAX sees {len(devices)} GPU(s); use 'cuda:0' or 'cpu'")
    return devices[_gpu_index(name)]


def use_jax_device(name: str) -> None:
    """Makes the device ``name`` names (:func:`jax_device`) JAX's default in this process: where the next
    arrays and jitted calls go. Call it before the learner's networks are built."""
    import jax

    jax.config.update("jax_default_device", jax_device(name))
