"""Counterfactual GVFs learned offline: questions, network, behaviour discriminator, learner, evaluation.

``cfpred.gvf.load(MODEL_DIR)`` returns a trained :class:`GVFModel`; ``model.predict(observation)`` gives psi.
"""

from cfpred.gvf.learner import CORRECTIONS, GVFLearner, GVFTrainConfig, train_gvf
from cfpred.gvf.model import GVFModel, GVFModelError, load
from cfpred.gvf.questions import GVFQuestions, PreviousActionGaussianDemon

__all__ = [
    "CORRECTIONS",
    "GVFLearner",
    "GVFModel",
    "GVFModelError",
    "GVFQuestions",
    "GVFTrainConfig",
    "PreviousActionGaussianDemon",
    "load",
    "train_gvf",
]
