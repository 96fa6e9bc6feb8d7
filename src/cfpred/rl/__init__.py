"""Online RL on counterfactual predictions: state and reward wrappers, SAC training."""

from cfpred.rl.wrappers import (
    AuxiliaryRewardWrapper,
    CounterfactualStateWrapper,
    InfoStateWrapper,
    ScaledActionWrapper,
    check_gvf_matches_env,
)

__all__ = [
    "AuxiliaryRewardWrapper",
    "CounterfactualStateWrapper",
    "InfoStateWrapper",
    "ScaledActionWrapper",
    "check_gvf_matches_env",
]
