"""The offline GVF learner: right answers on a problem with a known solution, resume, model files."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from cfpred.data import load_dataset
from cfpred.gvf import GVFLearner, GVFModelError, GVFQuestions, GVFTrainConfig, PreviousActionGaussianDemon, load
from cfpred.gvf import learner as learner_module
from cfpred.gvf.buffer import effective_sample_size
from cfpred.gvf.learner import resampling_text
from cfpred.gvf.questions import demon_from_config
from cfpred.gvf.synthetic import LinearGaussianProblem

PROBLEM = LinearGaussianProblem()
QUESTIONS = GVFQuestions(
    gammas=(0.0, 0.5, 0.9),
    cumulant_key="cumulant",
    cumulant_dim=2,
    demon=PreviousActionGaussianDemon(PROBLEM.demon_std),
)
SYNTHETIC_CONFIG = GVFTrainConfig(
    steps=3000,
    batch_size=256,
    hidden_size=64,
    discriminator_warmup_steps=600,
    rho_refresh_interval=500,
    holdout_fraction=0.0,
    checkpoint_interval=10**6,
    learning_rate=1e-3,
    discriminator_learning_rate=1e-3,
    target_update_rate=0.01,
)


@pytest.fixture(scope="module")
def synthetic_learners(tmp_path_factory) -> dict[str, GVFLearner]:
    """One learner per correction, trained on the same 20k transitions of the linear-Gaussian problem."""
    torch.set_num_threads(2)
    dataset = PROBLEM.dataset(20_000, seed=0)
    learners = {}
    arms = {
        "none": {"correction": "none"},
        "is": {"correction": "is"},
        "ir": {"correction": "ir"},
        "ir_recorded": {"correction": "ir", "behaviour": "recorded"},
    }
    for name, settings in arms.items():
        config = dataclasses.replace(SYNTHETIC_CONFIG, **settings)
        learner = GVFLearner(dataset, tmp_path_factory.mktemp(name), config, QUESTIONS)
        learner.train(progress=False)
        learners[name] = learner
    return learners


def _nrmse(learner: GVFLearner) -> list[float]:
    rng = np.random.default_rng(1)
    states = rng.uniform(-1, 1, (500, 2))
    prev_actions = rng.uniform(-0.5, 0.5, (500, 2))
    psi = learner.model.predict({"joints": states.astype(np.float32), "prev_action": prev_actions.astype(np.float32)})
    errors = []
    for g, gamma in enumerate(QUESTIONS.gammas):
        truth = PROBLEM.true_values(states, prev_actions, gamma)
        errors.append(float(np.sqrt(((psi[:, 2 * g : 2 * g + 2] - truth) ** 2).mean()) / truth.std()))
    return errors


@pytest.mark.parametrize("correction", ["ir", "is", "ir_recorded"])
def test_corrected_learner_converges_to_the_demon_values(synthetic_learners, correction) -> None:
    """Normalised RMSE against the exact values: below 0.05 at gamma 0 and 0.5, below 0.2 at gamma 0.9."""
    errors = _nrmse(synthetic_learners[correction])
    assert errors[0] < 0.05 and errors[1] < 0.05, errors
    assert errors[2] < 0.2, errors


def test_uncorrected_learner_is_measurably_biased(synthetic_learners) -> None:
    uncorrected = _nrmse(synthetic_learners["none"])
    corrected = _nrmse(synthetic_learners["ir"])
    assert uncorrected[2] > 1.0  # it predicts the behaviour policy's drift, not the demon's
    assert uncorrected[2] > 5 * corrected[2]


def test_discriminator_recovers_the_behaviour_density_ratio(synthetic_learners) -> None:
    """log rho from the discriminator vs the exact log tau - log mu: correlation > 0.98, median error < 0.3 nats."""
    learner = synthetic_learners["ir"]
    data = learner.data
    index = torch.arange(4000)
    states = data.states(data.obs_index[index])
    estimated = learner.log_rho(index, learner.model.state_features(*states), states[2]).numpy()
    dataset = PROBLEM.dataset(20_000, seed=0)
    exact = (
        QUESTIONS.demon.log_prob(data.actions[index], states[2]).numpy()
        - dataset.infos["behaviour_log_prob"][dataset.next_obs_index[:4000]]
    )
    assert np.corrcoef(estimated, exact)[0, 1] > 0.98
    assert np.median(np.abs(estimated - exact)) < 0.3


def test_the_recorded_behaviour_density_replaces_the_discriminator(synthetic_learners) -> None:
    """With ``behaviour="recorded"`` rho is the exact tau / mu of the data, and the discriminator is never trained."""
    learner = synthetic_learners["ir_recorded"]
    data = learner.data
    index = torch.arange(4000)
    states = data.states(data.obs_index[index])
    dataset = PROBLEM.dataset(20_000, seed=0)
    exact = (
        QUESTIONS.demon.log_prob(data.actions[index], states[2]).double().numpy()
        - dataset.infos["behaviour_log_prob"][dataset.next_obs_index[:4000]]
    )
    np.testing.assert_allclose(learner.log_rho(index, learner.model.state_features(*states), states[2]).numpy(), exact)
    untrained = GVFLearner(dataset, learner.out.parent / "untrained", learner.config, QUESTIONS).discriminator
    for (name, a), (_, b) in zip(learner.discriminator.state_dict().items(), untrained.state_dict().items()):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=name)


def test_recorded_behaviour_refuses_data_without_log_densities(tmp_path: Path) -> None:
    dataset = PROBLEM.dataset(500, seed=3)
    dataset.infos["behaviour_log_prob"][dataset.next_obs_index[:7]] = np.nan  # e.g. an operator's actions
    config = dataclasses.replace(SYNTHETIC_CONFIG, behaviour="recorded")
    with pytest.raises(ValueError, match="7 of the 500 training transitions have none"):
        GVFLearner(dataset, tmp_path, config, QUESTIONS)


def test_rho_clip_bounds_every_priority_and_spreads_the_resampling(tmp_path: Path) -> None:
    """Clipped at the data's mean rho, no transition's priority exceeds it and more of the data is drawn."""
    dataset = PROBLEM.dataset(4000, seed=3)
    config = dataclasses.replace(SYNTHETIC_CONFIG, steps=300, discriminator_warmup_steps=200, behaviour="recorded")
    unclipped = GVFLearner(dataset, tmp_path / "unclipped", config, QUESTIONS)
    unclipped.train(progress=False)
    clipped = GVFLearner(dataset, tmp_path / "clipped", dataclasses.replace(config, rho_clip=1.0), QUESTIONS)
    clipped.train(progress=False)
    assert clipped.rho_mean == pytest.approx(unclipped.rho_mean)  # the same rho before the clip
    assert clipped.tree.priorities.max() <= clipped.rho_mean * (1 + 1e-12)
    clipped_ess = effective_sample_size(clipped.tree.priorities)
    assert clipped_ess > 2 * effective_sample_size(unclipped.tree.priorities)


def test_the_resampling_summary_measures_how_few_transitions_carry_rho(synthetic_learners) -> None:
    """The summary's effective sample size is the exact density ratio's within 20 %; no correction, no summary."""
    learner = synthetic_learners["ir"]
    data = learner.data
    states = data.states(data.obs_index)
    dataset = PROBLEM.dataset(20_000, seed=0)
    behaviour_log_prob = dataset.infos["behaviour_log_prob"][dataset.next_obs_index]
    exact_log_rho = QUESTIONS.demon.log_prob(data.actions, states[2]).numpy() - behaviour_log_prob
    exact = effective_sample_size(np.exp(exact_log_rho - exact_log_rho.max()))
    summary = learner.resampling_summary()
    assert summary is not None and abs(summary["effective_sample_size"] / exact - 1) < 0.2, (summary, exact)
    assert 0.01 < summary["top_1_percent_mass"] < 1
    assert summary["controllers"] == {"behaviour": {"transitions": 1.0, "rho_mass": pytest.approx(1.0)}}
    assert json.loads((learner.out / "config.json").read_text())["resampling"] == summary
    assert synthetic_learners["none"].resampling_summary() is None
    assert "effective sample size" in resampling_text(summary)


def test_resumed_training_equals_uninterrupted_training(tmp_path: Path, monkeypatch) -> None:
    dataset = PROBLEM.dataset(2000, seed=3)
    config = dataclasses.replace(
        SYNTHETIC_CONFIG, steps=80, discriminator_warmup_steps=20, rho_refresh_interval=30, checkpoint_interval=25
    )
    uninterrupted = GVFLearner(dataset, tmp_path / "a", config, QUESTIONS).train(progress=False)

    original = GVFLearner.gvf_update

    def crash_at_60(self):
        if self.step == 60:
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(learner_module.GVFLearner, "gvf_update", crash_at_60)
    with pytest.raises(KeyboardInterrupt):
        GVFLearner(dataset, tmp_path / "b", config, QUESTIONS).train(progress=False)
    monkeypatch.setattr(learner_module.GVFLearner, "gvf_update", original)
    resumed_learner = GVFLearner(dataset, tmp_path / "b", config, QUESTIONS)
    assert resumed_learner.try_resume() and resumed_learner.step == 50
    resumed = GVFLearner(dataset, tmp_path / "b", config, QUESTIONS).train(progress=False)
    for (name, a), (_, b) in zip(uninterrupted.state_dict().items(), resumed.state_dict().items()):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=name)


def test_resume_refuses_a_checkpoint_of_another_configuration(tmp_path: Path) -> None:
    dataset = PROBLEM.dataset(500, seed=3)
    config = dataclasses.replace(SYNTHETIC_CONFIG, steps=10, checkpoint_interval=5, discriminator_warmup_steps=2)
    GVFLearner(dataset, tmp_path, config, QUESTIONS).train(progress=False)
    with pytest.raises(ValueError, match="another training config"):
        GVFLearner(dataset, tmp_path, dataclasses.replace(config, learning_rate=0.1), QUESTIONS).try_resume()


def test_image_model_on_real_data_saves_loads_and_predicts(tiny_dataset_dir: Path, tmp_path: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    config = GVFTrainConfig(
        steps=30,
        batch_size=16,
        discriminator_warmup_steps=10,
        rho_refresh_interval=10,
        checkpoint_interval=15,
        holdout_fraction=0.25,
    )
    model = GVFLearner(dataset, tmp_path, config).train(progress=False)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["training"]["correction"] == "ir" and saved["holdout_episodes"] == [3]
    assert saved["dataset"]["fingerprint"] and saved["network"]["image_size"] == 84
    loaded = load(tmp_path)
    observation = {key: dataset.observations[key][5] for key in ("image", "joints", "prev_action")}
    psi = loaded.predict(observation)
    assert psi.shape == (24,) and np.all(np.isfinite(psi))
    np.testing.assert_allclose(psi, model.eval().predict(observation), rtol=1e-6)
    batch = {key: dataset.observations[key][:8] for key in ("image", "joints", "prev_action")}
    np.testing.assert_allclose(loaded.predict(batch)[5], psi, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="image"):
        loaded.predict({**observation, "image": observation["image"][:40]})
    with pytest.raises(ValueError, match="joints"):
        loaded.predict({**observation, "joints": np.zeros(6)})


def test_image_shift_augments_the_td_update_reproducibly(tiny_dataset_dir: Path, tmp_path: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    config = GVFTrainConfig(steps=6, batch_size=8, discriminator_warmup_steps=3, checkpoint_interval=10, seed=2)

    def trained(name: str, image_shift: int) -> dict[str, torch.Tensor]:
        learner = GVFLearner(dataset, tmp_path / name, dataclasses.replace(config, image_shift=image_shift))
        return learner.train(progress=False).state_dict()

    shifted, again, plain = trained("a", 4), trained("b", 4), trained("c", 0)
    assert all(torch.equal(shifted[name], again[name]) for name in shifted)
    assert any(not torch.equal(shifted[name], plain[name]) for name in shifted)
    assert json.loads((tmp_path / "a" / "config.json").read_text())["training"]["image_shift"] == 4
    with pytest.raises(ValueError, match="image_shift must be >= 0"):
        GVFTrainConfig(image_shift=-1)


def test_a_gvf_without_joints_reads_the_pose_from_the_image_alone(tiny_dataset_dir: Path, tmp_path: Path) -> None:
    dataset = load_dataset(tiny_dataset_dir)
    config = GVFTrainConfig(
        steps=4, batch_size=8, discriminator_warmup_steps=2, checkpoint_interval=10, read_joints=False
    )
    GVFLearner(dataset, tmp_path, config).train(progress=False)
    loaded = load(tmp_path)
    assert loaded.network_config.read_joints is False
    observation = {key: dataset.observations[key][5] for key in ("image", "joints", "prev_action")}
    moved = {**observation, "joints": observation["joints"] + 0.5}
    np.testing.assert_array_equal(loaded.predict(moved), loaded.predict(observation))  # the joints do not enter
    other = {**observation, "image": dataset.observations["image"][40]}
    assert not np.array_equal(loaded.predict(other), loaded.predict(observation))  # the image does
    with pytest.raises(ValueError, match="joints"):
        loaded.predict({**observation, "joints": np.zeros(6)})  # still 7 of them, as the env gives
    with pytest.raises(ValueError, match="reads no joints needs images"):
        GVFLearner(PROBLEM.dataset(100, seed=3), tmp_path / "vectors", config, QUESTIONS)


def test_separate_networks_per_gamma(tmp_path: Path) -> None:
    dataset = PROBLEM.dataset(500, seed=3)
    config = dataclasses.replace(SYNTHETIC_CONFIG, steps=5, separate_networks=True, checkpoint_interval=5)
    model = GVFLearner(dataset, tmp_path, config, QUESTIONS).train(progress=False)
    assert len(model.networks) == 3
    assert load(tmp_path).predict({"joints": np.zeros(2), "prev_action": np.zeros(2)}).shape == (6,)


def test_layer_norm_heads_train_save_and_load(tmp_path: Path) -> None:
    dataset = PROBLEM.dataset(500, seed=3)
    config = dataclasses.replace(SYNTHETIC_CONFIG, steps=5, layer_norm=True, checkpoint_interval=5)
    model = GVFLearner(dataset, tmp_path, config, QUESTIONS).train(progress=False)
    assert sum(isinstance(layer, torch.nn.LayerNorm) for layer in model.networks[0].head) == 2
    observation = {"joints": np.full(2, 0.3, np.float32), "prev_action": np.full(2, -0.1, np.float32)}
    np.testing.assert_array_equal(load(tmp_path).predict(observation), model.predict(observation))


def test_loading_an_incomplete_model_directory_says_what_is_missing(tmp_path: Path) -> None:
    with pytest.raises(GVFModelError, match="config.json"):
        load(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"format_version": 1, **_model_config()}))
    with pytest.raises(GVFModelError, match="model.pt"):
        load(tmp_path)


def _model_config() -> dict:
    from cfpred.gvf.model import GVFModel
    from cfpred.gvf.network import NetworkConfig

    return GVFModel(QUESTIONS, NetworkConfig(None, 2, 2, 6, 16)).to_config()


def test_questions_round_trip_and_validation() -> None:
    assert GVFQuestions.from_config(QUESTIONS.to_config()) == QUESTIONS
    assert GVFQuestions().num_outputs == 24
    with pytest.raises(ValueError, match="gammas"):
        GVFQuestions(gammas=(0.5, 1.0))
    with pytest.raises(ValueError, match="unknown demon"):
        demon_from_config({"type": "teleport"})


def test_demon_density_is_the_papers_gaussian() -> None:
    demon = PreviousActionGaussianDemon()
    prev = torch.zeros(1, 7)
    # N(0, 0.0025 I) in 7-D at its mean: -7/2 log(2 pi 0.0025)
    assert demon.log_prob(prev, prev).item() == pytest.approx(-3.5 * np.log(2 * np.pi * 0.0025), rel=1e-6)


def test_unknown_cumulant_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not an info"):
        GVFLearner(
            PROBLEM.dataset(100, seed=0),
            tmp_path,
            SYNTHETIC_CONFIG,
            dataclasses.replace(QUESTIONS, cumulant_key="force"),
        )


def test_bad_train_config_raises() -> None:
    with pytest.raises(ValueError, match="correction"):
        GVFTrainConfig(correction="magic")  # type: ignore[arg-type]


def test_a_diverging_loss_stops_training_without_a_model(tmp_path: Path, monkeypatch) -> None:
    dataset = PROBLEM.dataset(500, seed=3)
    config = dataclasses.replace(SYNTHETIC_CONFIG, steps=20, checkpoint_interval=5, discriminator_warmup_steps=2)
    original = GVFLearner.gvf_update

    def nan_at_12(self):
        scalars = original(self)
        return {**scalars, "td_loss": float("nan")} if self.step == 12 else scalars

    monkeypatch.setattr(learner_module.GVFLearner, "gvf_update", nan_at_12)
    with pytest.raises(learner_module.TrainingDivergedError, match="diverged at step 12"):
        GVFLearner(dataset, tmp_path, config, QUESTIONS).train(progress=False)
    assert not (tmp_path / "model.pt").exists() and (tmp_path / "checkpoint.pt").exists()
