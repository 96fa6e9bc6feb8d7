"""The policy's state: one named provider per representation, chosen by ``PolicyTrainConfig.state``.

A provider maps what the env gives at a step (the raw observation Dict, and the info in which
:class:`~cfpred.rl.wrappers.PsiWrapper` has put psi when a part of the run needs it) to a feature vector.
:class:`~cfpred.rl.wrappers.StateWrapper` appends the joint torques F_t (unless the run drops force) and
makes that the policy's observation. The same method maps a whole dataset in one batch
(:mod:`cfpred.rl.prior`), so that prior data and online steps go through one mapping.

| name | features | needs |
|------|----------|-------|
| ``psi`` | the GVF's counterfactual predictions psi_t / their output scale (24-D; 6 per kept gamma) | the GVF, images |
| ``true_pose`` | the simulator's relative pose / (0.1 m, 0.3 rad) (6-D) | nothing: the upper bound, no image |
| ``classifier_features`` | a success classifier's last hidden layer / its spread (24-D) | its model, ``state_model`` |
| ``pose_features`` | a pose regressor's last hidden layer / its spread (24-D) | its model, ``state_model`` |
| ``end_to_end`` | the image at 28 x 28, for a CNN encoder the RL losses train (:mod:`cfpred.rl.pixels`) | images |

A new representation is one subclass of :class:`StateProvider`, one entry in :data:`STATES` and one test.
This module imports neither torch nor gymnasium, so that the config and the command line can list the names.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar, Protocol

import numpy as np

if TYPE_CHECKING:
    from cfpred.gvf.model import GVFModel
    from cfpred.representations.config import RepresentationKind

TRUE_POSE_SCALE = np.array([0.1, 0.1, 0.1, 0.3, 0.3, 0.3], np.float32)
"""Scale of the true relative pose (m, m, m, rad, rad, rad): the spread of the episodes' start poses, so
that the features are of order one."""


END_TO_END_SIDE = 28
"""Side of the end-to-end baseline's images: the env's 84 x 84 averaged over 3 x 3 blocks. The slot's hole
still shows at 28 (at 21 it is a blur), and a gradient step of the pixel learner costs 34 ms at batch 128
on one core, against 138 ms at 42 (``benchmarks/pixel_speed.py``)."""


class StateSettings(Protocol):
    """What a state provider reads of a run's settings (``PolicyTrainConfig`` has it): named here, not
    imported, so that the config can check its state's name against :data:`STATES`."""

    @property
    def state(self) -> str: ...
    @property
    def state_model(self) -> str | None: ...
    @property
    def psi_gammas(self) -> tuple[float, ...] | None: ...


class StateProvider(abc.ABC):
    """Maps (observation, info) to the policy's features, for one step or for a batch.

    Attributes:
        needs_psi: The features read ``info["psi"]``, so the env must run the GVF (and render images).
        needs_image: The features read ``observation["image"]`` (``needs_psi`` implies images anyway).
        needs_model: The provider loads a trained model from ``PolicyTrainConfig.state_model``.
        info_keys: The info entries :meth:`features` reads (``psi`` included when it does).
        image_size: The image side the provider's own model was trained on (None: it has no image model).
    """

    needs_psi: ClassVar[bool] = False
    needs_image: ClassVar[bool] = False
    needs_model: ClassVar[bool] = False
    info_keys: ClassVar[tuple[str, ...]] = ()
    image_size: int | None = None

    @classmethod
    def build(cls, config: StateSettings, gvf: GVFModel | None) -> StateProvider:
        """The provider for a run of ``config`` with this GVF (None: the run has none)."""
        return cls()

    @property
    @abc.abstractmethod
    def size(self) -> int:
        """Length of the feature vector."""

    @abc.abstractmethod
    def features(self, observation: Mapping[str, np.ndarray], info: Mapping[str, np.ndarray]) -> np.ndarray:
        """The features of one step (arrays of one step) or of a batch (arrays with a leading batch axis)."""


class PsiState(StateProvider):
    """psi_t divided by the GVF's output scale (the paper's counterfactual predictions, of order one), at
    every horizon of the GVF or at those chosen (the horizon ablation).

    Args:
        model: The frozen GVF whose predictions ``info["psi"]`` holds.
        gammas: The discounts whose predictions are kept, each one of the GVF's; None keeps all.

    Raises:
        ValueError: a discount of ``gammas`` is not one of the GVF's.
    """

    needs_psi = True
    needs_image = True
    info_keys = ("psi",)

    def __init__(self, model: GVFModel, gammas: tuple[float, ...] | None = None) -> None:
        output_gammas = model.questions.output_gammas()
        if gammas is None:
            self.keep = np.arange(len(output_gammas))
        else:
            missing = [g for g in gammas if not np.any(np.isclose(model.questions.gammas, g))]
            if missing:
                raise ValueError(
                    f"psi_gammas {missing} are not discounts of the GVF; its discounts: {list(model.questions.gammas)}"
                )
            self.keep = np.flatnonzero([np.any(np.isclose(gammas, g)) for g in output_gammas])
        self.scale = model.output_scale.numpy().astype(np.float32)[self.keep]
        self.gammas = output_gammas[self.keep]
        """The discount of each feature."""

    @classmethod
    def build(cls, config: StateSettings, gvf: GVFModel | None) -> PsiState:
        """psi of the run's GVF, at the run's ``psi_gammas``.

        Raises:
            ValueError: the run has no GVF, or asks for a discount the GVF does not predict at.
        """
        if gvf is None:
            raise ValueError("state 'psi' needs a GVF model (--gvf)")
        return cls(gvf, config.psi_gammas)

    @property
    def size(self) -> int:
        """The number of predictions kept."""
        return len(self.scale)

    def features(self, observation: Mapping[str, np.ndarray], info: Mapping[str, np.ndarray]) -> np.ndarray:
        """psi / scale at the kept horizons."""
        return np.asarray(info["psi"], np.float32)[..., self.keep] / self.scale


class TruePoseState(StateProvider):
    """The simulator's pose of the target relative to the end-effector, scaled by :data:`TRUE_POSE_SCALE`.

    What no image-based representation can beat: the upper bound of the representation comparison, and a
    check that control and reward work apart from perception. Needs no image, so its env renders none.
    """

    info_keys = ("relative_pose",)

    @property
    def size(self) -> int:
        """Position (3) and rotation vector (3)."""
        return 6

    def features(self, observation: Mapping[str, np.ndarray], info: Mapping[str, np.ndarray]) -> np.ndarray:
        """relative pose / scale."""
        return np.asarray(info["relative_pose"], np.float32) / TRUE_POSE_SCALE


class ImageModelFeatures(StateProvider):
    """The second-to-last layer of a representation network trained offline (:mod:`cfpred.representations`),
    each feature divided by its standard deviation over the training images (the model's ``feature_scale``),
    so that the baselines' states are of order one as psi's is.

    Args:
        model_dir: The model's directory (``cfpred train-representation``), of kind :attr:`kind`.
    """

    needs_image = True
    needs_model = True
    kind: ClassVar[RepresentationKind]

    def __init__(self, model_dir: str) -> None:
        from cfpred.representations.model import load

        self.model, _ = load(model_dir, self.kind)
        self.image_size = self.model.config.image_size
        self.scale = self.model.feature_scale.numpy()

    @classmethod
    def build(cls, config: StateSettings, gvf: GVFModel | None) -> ImageModelFeatures:
        """The features of ``config.state_model``."""
        if config.state_model is None:
            raise ValueError(f"state {config.state!r} needs its model: --state-model DIR")
        return cls(config.state_model)

    @property
    def size(self) -> int:
        """The feature layer's width."""
        return self.model.config.feature_dim

    def features(self, observation: Mapping[str, np.ndarray], info: Mapping[str, np.ndarray]) -> np.ndarray:
        """The feature layer's activations on the image / their scale."""
        return self.model.features_of(observation["image"]) / self.scale


class ClassifierFeatures(ImageModelFeatures):
    """A success classifier's features: the paper's reward-classifier baseline (Vecerik et al. 2017, 2019)."""

    kind = "classifier"


class PoseFeatures(ImageModelFeatures):
    """A pose regressor's features: the paper's pose-regression baseline (Zeng et al. 2018)."""

    kind = "pose"


class EndToEndState(StateProvider):
    """The image itself, for the paper's end-to-end baseline: a CNN encoder trained by the RL losses alone.

    The features are the image averaged over square blocks to :data:`END_TO_END_SIDE` pixels a side, in
    [0, 1], flattened channel last; the agent's networks start with :class:`cfpred.rl.pixels.PixelEncoder`,
    which maps them to 24 values, the size of psi. Nothing is pre-trained.
    """

    needs_image = True
    pixel_side: ClassVar[int] = END_TO_END_SIDE

    @property
    def size(self) -> int:
        """The pooled image's values."""
        return self.pixel_side * self.pixel_side * 3

    def features(self, observation: Mapping[str, np.ndarray], info: Mapping[str, np.ndarray]) -> np.ndarray:
        """The pooled image / 255, flattened.

        Raises:
            ValueError: the image's side is not a multiple of :data:`END_TO_END_SIDE`.
        """
        image = np.asarray(observation["image"])
        side, batch = image.shape[-2], image.shape[:-3]
        if side % self.pixel_side:
            raise ValueError(
                f"state 'end_to_end' pools images to {self.pixel_side} x {self.pixel_side}: their side must be a "
                f"multiple of {self.pixel_side}, got {side}"
            )
        block = side // self.pixel_side
        pooled = image.reshape(*batch, self.pixel_side, block, self.pixel_side, block, 3).mean(axis=(-4, -2))
        return (pooled.reshape(*batch, -1) / 255.0).astype(np.float32)


STATES: dict[str, type[StateProvider]] = {
    "psi": PsiState,
    "true_pose": TruePoseState,
    "classifier_features": ClassifierFeatures,
    "pose_features": PoseFeatures,
    "end_to_end": EndToEndState,
}
"""Every state by its name in ``PolicyTrainConfig.state`` and ``--state``."""


def build_state(config: StateSettings, gvf: GVFModel | None) -> StateProvider:
    """The provider of ``config.state`` for a run with this GVF (None when the run has none).

    Raises:
        ValueError: an unknown name, or a state that needs the GVF or its model without one.
        RepresentationError: the state's model is missing or of another kind.
    """
    if config.state not in STATES:
        raise ValueError(f"unknown state {config.state!r}; choose one of {', '.join(STATES)}")
    return STATES[config.state].build(config, gvf)
