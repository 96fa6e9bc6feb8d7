"""Controllers that drive the peg-in-hole env: PBVS toward the taught target, random actions, and a handover.

The names below are imported on first use, so that ``cfpred.controllers.settings`` stays light (no MuJoCo).
"""

import importlib
from typing import Any

_HOMES = {
    "BoxActionDistribution": "cfpred.controllers.distributions",
    "Controller": "cfpred.controllers.base",
    "HandoverController": "cfpred.controllers.handover",
    "PBVSController": "cfpred.controllers.pbvs",
    "RandomController": "cfpred.controllers.random",
    "CONTROLLER_NAMES": "cfpred.controllers.settings",
    "ControllerName": "cfpred.controllers.settings",
    "ControllerSettings": "cfpred.controllers.settings",
    "make_controller": "cfpred.controllers.factory",
}
__all__ = list(_HOMES)


def __getattr__(name: str) -> Any:
    """The public name ``name`` from the module it lives in."""
    if name not in _HOMES:
        raise AttributeError(f"module 'cfpred.controllers' has no attribute {name!r}")
    return getattr(importlib.import_module(_HOMES[name]), name)
