"""cfpred: offline learning of counterfactual predictions for robotic reinforcement learning.

Importing the package registers its Gymnasium environments (``cfpred/PegInHole-v1``). On a machine
without a display it selects MuJoCo's headless EGL backend (``MUJOCO_GL=egl``) unless the user chose one;
this must happen before MuJoCo is first imported.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from cfpred.envs import ENV_IDS, register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["ENV_IDS", "__version__"]
