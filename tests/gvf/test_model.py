"""GVFModel's forward passes agree with each other."""

import pytest
import torch

from cfpred.gvf import GVFQuestions
from cfpred.gvf.model import GVFModel
from cfpred.gvf.network import NetworkConfig


@pytest.mark.parametrize("separate_networks", [False, True])
def test_forward_with_features_matches_the_separate_passes(separate_networks: bool) -> None:
    torch.manual_seed(0)
    questions = GVFQuestions()
    outputs = questions.cumulant_dim if separate_networks else questions.num_outputs
    model = GVFModel(
        questions,
        NetworkConfig(image_size=36, joint_dim=7, action_dim=7, num_outputs=outputs, hidden_size=32),
        separate_networks,
    )
    images = torch.randint(0, 256, (5, 36, 36, 3), dtype=torch.uint8)
    joints, prev_actions = torch.randn(5, 7), torch.rand(5, 7) * 2 - 1
    prediction, features = model.forward_normalised_with_features(images, joints, prev_actions)
    assert prediction.shape == (5, questions.num_outputs)
    torch.testing.assert_close(prediction, model.forward_normalised(images, joints, prev_actions))
    torch.testing.assert_close(features, model.state_features(images, joints, prev_actions))
