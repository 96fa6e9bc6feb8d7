"""The peg-in-hole task's identifiers and success thresholds: light on purpose (no MuJoCo), so that the
rewards, the configs and the command line read them without building an env."""

PEG_IN_HOLE_ID = "cfpred/PegInHole-v1"
"""The registered env id; its version goes up whenever the dynamics change (``PegInHoleEnv``'s history)."""
PEG_IN_HOLE_REAL_ID = "cfpred/PegInHoleReal-v0"
"""The real robot's env (``PegInHoleRealEnv``), as robot datasets record it; not registered with Gymnasium,
since it is built on a robot cell (:mod:`cfpred.robot.cells`), not from keyword arguments."""

MAX_EPISODE_STEPS = 100
"""The registered time limit (steps at 30 Hz)."""

SUCCESS_DEPTH = 0.02
"""m: default insertion depth of the peg tip below the hole entrance that counts as success."""

SUCCESS_TILT = 0.1
"""rad: largest tilt of the peg axis from the hole axis that counts as success; the clearance allows about
4 degrees once inside the hole."""

SLOT_X_RANGE = (0.45, 0.6)
"""m: where the slot's origin may stand along the base frame's x axis."""
SLOT_Y_RANGE = (-0.12, 0.12)
"""m: the same along y."""
SLOT_YAW_RANGE = (-0.3, 0.3)
"""rad: the slot's rotation about the vertical."""
GRASP_OFFSET_RANGE = (-0.01, 0.01)
"""m: the peg's shift along its axis from the nominal grasp."""
GRASP_TILT_RANGE = (-0.087, 0.087)
"""rad: the peg's rotation about the fingers' closing axis (about 5 degrees)."""

IMAGE_SIZE = 84
"""Side of the wrist camera's square image by default (pixels)."""
