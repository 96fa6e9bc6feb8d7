"""Baseline representations: training with a held-out figure, exact resume, files, and their states."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from cfpred.data import load_dataset
from cfpred.gvf import load as load_gvf
from cfpred.representations import train as train_module
from cfpred.representations.config import RepresentationTrainConfig
from cfpred.representations.model import RepresentationError, RepresentationNet, RepresentationNetConfig, load, save
from cfpred.representations.train import describe, train_representation
from cfpred.rl.config import PolicyTrainConfig
from cfpred.rl.wrappers import make_online_env


@pytest.fixture(scope="module")
def classifier_dir(success_dataset: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("classifier") / "model"
    config = RepresentationTrainConfig(kind="classifier", steps=30, batch_size=16, holdout_fraction=0.34)
    figures = train_representation(load_dataset(success_dataset), out, config, progress=False)
    assert 0 <= figures["balanced_accuracy"] <= 1 and figures["held_out_images"] > 0
    assert "held-out balanced accuracy" in describe(figures)
    return out


def test_the_pose_regressor_reports_its_error_in_mm_and_degrees(success_dataset: Path, tmp_path: Path) -> None:
    config = RepresentationTrainConfig(kind="pose", steps=30, batch_size=16, holdout_fraction=0.34)
    figures = train_representation(load_dataset(success_dataset), tmp_path / "pose", config, progress=False)
    assert np.isfinite([figures["position_rmse_mm"], figures["rotation_rmse_deg"]]).all()
    assert figures["mean_answer_position_rmse_mm"] > 0
    assert "mm" in describe(figures) and "deg" in describe(figures)
    model, saved = load(tmp_path / "pose", "pose")
    assert saved["held_out"] == figures and model.config.feature_dim == 24
    assert not (tmp_path / "pose" / "checkpoint.pt").exists()


def test_a_diverging_loss_stops_training_without_a_model(success_dataset: Path, tmp_path: Path, monkeypatch) -> None:
    from cfpred.gvf.learner import TrainingDivergedError

    calls = {"n": 0}
    original = torch.nn.MSELoss.forward

    def nan_at_third(self, prediction, target):
        calls["n"] += 1
        loss = original(self, prediction, target)
        return loss * float("nan") if calls["n"] == 3 else loss

    monkeypatch.setattr(torch.nn.MSELoss, "forward", nan_at_third)
    config = RepresentationTrainConfig(
        kind="pose", steps=10, batch_size=8, checkpoint_interval=2, holdout_fraction=0.34
    )
    with pytest.raises(TrainingDivergedError, match="pose training diverged at step 2"):
        train_representation(load_dataset(success_dataset), tmp_path / "pose", config, progress=False)
    assert not (tmp_path / "pose" / "model.pt").exists() and (tmp_path / "pose" / "checkpoint.pt").exists()


def test_an_interrupted_training_resumes_to_the_same_weights(
    success_dataset: Path, tmp_path: Path, monkeypatch
) -> None:
    dataset = load_dataset(success_dataset)
    config = RepresentationTrainConfig(
        kind="pose", steps=20, batch_size=8, checkpoint_interval=10, holdout_fraction=0.34
    )
    train_representation(dataset, tmp_path / "whole", config, progress=False)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    original = train_module._held_out_figures
    monkeypatch.setattr(train_module, "_held_out_figures", killed)
    for name in ("resumed", "other"):
        with pytest.raises(KeyboardInterrupt):
            train_representation(dataset, tmp_path / name, config, progress=False)
        assert (tmp_path / name / "checkpoint.pt").is_file()  # the one of step 10
    monkeypatch.setattr(train_module, "_held_out_figures", original)
    train_representation(dataset, tmp_path / "resumed", config, progress=False)
    whole, resumed = load(tmp_path / "whole")[0].state_dict(), load(tmp_path / "resumed")[0].state_dict()
    assert all(torch.equal(whole[name], resumed[name]) for name in whole)
    longer = dataclasses.replace(config, steps=30)
    with pytest.raises(ValueError, match="another configuration"):
        train_representation(dataset, tmp_path / "other", longer, progress=False)


def test_the_classifier_sees_its_share_of_success_images(success_dataset: Path, tmp_path: Path, monkeypatch) -> None:
    shares = []
    original = torch.nn.BCEWithLogitsLoss.forward

    def recording(self, logits, targets):
        shares.append(float(targets.mean()))
        return original(self, logits, targets)

    monkeypatch.setattr(torch.nn.BCEWithLogitsLoss, "forward", recording)
    config = RepresentationTrainConfig(
        kind="classifier", steps=3, batch_size=16, positive_fraction=0.25, holdout_fraction=0.34
    )
    train_representation(load_dataset(success_dataset), tmp_path / "c", config, progress=False)
    assert shares == [0.25] * 3


def test_bad_input_is_refused(success_dataset: Path, tiny_dataset_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unknown representation kind 'depth'"):
        RepresentationTrainConfig(kind="depth")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"positive_fraction must be in \(0, 1\), got 1.0"):
        RepresentationTrainConfig(kind="classifier", positive_fraction=1.0)
    with pytest.raises(ValueError, match="success and"):
        failures_only = load_dataset(tiny_dataset_dir)
        assert not failures_only.infos["is_success"].any()
        train_representation(failures_only, tmp_path / "c", RepresentationTrainConfig(kind="classifier", steps=1))
    with pytest.raises(RepresentationError, match="not a finished representation model"):
        load(tmp_path)


def test_classifier_features_are_the_policys_state(classifier_dir: Path, tiny_gvf_dir: Path) -> None:
    with pytest.raises(RepresentationError, match="classifier model, not a pose model"):
        load(classifier_dir, "pose")
    config = PolicyTrainConfig(state="classifier_features", state_model=str(classifier_dir), reward="oracle")
    env = make_online_env(config, None)
    observation, _ = env.reset(seed=0)
    image = env.get_wrapper_attr("last_observation")["image"]
    model, _ = load(classifier_dir)
    assert observation.shape == (31,)
    scaled = model.features_of(image) / model.feature_scale.numpy()
    np.testing.assert_allclose(observation[:24], scaled, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(model.features_of(image[None])[0], model.features_of(image), rtol=1e-5, atol=1e-6)
    # With the auxiliary reward the GVF runs too: both must see the same images.
    both = PolicyTrainConfig(gvf=str(tiny_gvf_dir), state="classifier_features", state_model=str(classifier_dir))
    assert make_online_env(both, load_gvf(tiny_gvf_dir)).reset(seed=0)[0].shape == (31,)


def test_the_states_features_have_unit_spread_on_the_training_images(
    classifier_dir: Path, success_dataset: Path
) -> None:
    from cfpred.gvf.learner import holdout_episodes
    from cfpred.rl.states import ClassifierFeatures

    dataset = load_dataset(success_dataset)
    training = np.setdiff1d(np.arange(dataset.num_episodes), holdout_episodes(dataset, 0.34))
    rows = train_module._rows(dataset, training)
    assert len(rows) <= train_module.SCALE_IMAGES  # the scale is measured on all of them
    state = ClassifierFeatures(str(classifier_dir))
    images = dataset.observations["image"][rows]
    spread = np.stack([state.features({"image": image}, {}) for image in images]).std(axis=0)
    live = spread > 0
    assert live.any()
    np.testing.assert_allclose(spread[live], 1.0, rtol=1e-3)
    np.testing.assert_array_equal(state.scale[~live], 1.0)  # units that never fire keep scale 1


def test_a_state_model_of_another_image_size_than_the_gvf_is_refused(tiny_gvf_dir: Path, tmp_path: Path) -> None:
    save(RepresentationNet(RepresentationNetConfig(kind="pose", image_size=64)), tmp_path / "small", {})
    config = PolicyTrainConfig(gvf=str(tiny_gvf_dir), state="pose_features", state_model=str(tmp_path / "small"))
    with pytest.raises(ValueError, match="the GVF sees 84 x 84 images and the state's model 64 x 64"):
        make_online_env(config, load_gvf(tiny_gvf_dir))
