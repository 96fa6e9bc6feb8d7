"""Offline GVF learning from data of an unknown behaviour policy: the paper's Algorithm 1.

Every step does two updates:

* **Behaviour discriminator** g(a, s), on a minibatch drawn uniformly from the data: each state once with
  its recorded action (z = 1) and once with an action drawn from the uniform eta on the action box (z = 0),
  binary cross-entropy. Its logit is log(mu_hat / eta) (Eq. 8), so
  log rho = log tau(a | s) - logit - log eta, entirely in log space; logits are clamped to
  ``[-max_logit, max_logit]`` so that no ratio over e^max_logit is ever formed.
* **GVF**, importance-weighted TD with a target network: y = c + gamma * (1 - terminated) * phi_target(s'),
  bootstrapping through time-limit truncations (the data's next observation is kept) but never through a
  success. The correction is one of

  - ``ir``: importance resampling (Schlegel et al. 2019): transitions drawn with probability proportional
    to rho from a sum tree, and the loss scaled by the minibatch-average rho_bar (Eq. 7);
  - ``is``: uniform draws, each squared TD error weighted by its rho (Eq. 4);
  - ``none``: uniform draws, no correction (learns the behaviour policy's values).

  rho is self-normalised (divided by its mean over the data) so that the step size does not depend on
  the discriminator's overall calibration; rho_bar is capped at ``max_rho_bar``. Two options depart from
  Algorithm 1 (``GVFTrainConfig``): ``rho_clip`` bounds each self-normalised rho (Retrace's and V-trace's
  truncation), and ``behaviour="recorded"`` takes mu from the log-densities the simulated controllers
  stored instead of from the discriminator (which is then not trained).

For the first ``discriminator_warmup_steps`` steps the GVF is trained without correction while the
discriminator learns. After that, the resampling priorities of the drawn transitions are refreshed every
step and those of all transitions every ``rho_refresh_interval`` steps, as the discriminator improves.

Outputs are learned in normalised units (see :class:`cfpred.gvf.model.GVFModel`): cumulants are divided by
their per-component standard deviation and multiplied by 1 - gamma.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from cfpred.data.dataset import OfflineDataset
from cfpred.devices import torch_device
from cfpred.files import directory_lock, read_sealed, write_sealed
from cfpred.gvf import model as model_io
from cfpred.gvf.augmentation import random_shift
from cfpred.gvf.buffer import SumTree, effective_sample_size
from cfpred.gvf.config import Behaviour, GVFTrainConfig
from cfpred.gvf.model import GVFModel
from cfpred.gvf.network import BehaviourDiscriminator, NetworkConfig
from cfpred.gvf.questions import GVFQuestions
from cfpred.manifest import claim_output

CHECKPOINT_FILE = "checkpoint.pt"


class TrainingDivergedError(ValueError):
    """A learner's loss or output became NaN or infinite: the GVF's or the discriminator's loss, a
    representation's loss, or an online agent's action."""


def dataset_fingerprint(dataset: OfflineDataset) -> str:
    """A short hash of a dataset's actions and episode seeds, to tie a model to the data that made it."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(dataset.actions).tobytes())
    digest.update(np.ascontiguousarray(dataset.episode_seeds).tobytes())
    return digest.hexdigest()[:16]


def holdout_episodes(dataset: OfflineDataset, fraction: float) -> np.ndarray:
    """Indices of the episodes kept out of training: the last ``fraction`` of them (at least one if > 0)."""
    count = math.ceil(dataset.num_episodes * fraction) if fraction > 0 else 0
    count = min(count, dataset.num_episodes - 1)
    return np.arange(dataset.num_episodes - count, dataset.num_episodes)


class _Tensors:
    """The training transitions of a dataset as tensors on the training's device, and the normalisation
    statistics."""

    def __init__(
        self,
        dataset: OfflineDataset,
        questions: GVFQuestions,
        holdout: np.ndarray,
        device: torch.device,
        behaviour: Behaviour,
    ) -> None:
        if questions.cumulant_key not in dataset.infos:
            raise ValueError(
                f"cumulant {questions.cumulant_key!r} is not an info of the dataset; available: {sorted(dataset.infos)}"
            )
        train = ~np.isin(dataset.episode_index, holdout)
        obs_index = dataset.obs_index[train]
        cumulants = np.asarray(dataset.infos[questions.cumulant_key], dtype=np.float32)[obs_index + 1]
        if cumulants.ndim != 2 or cumulants.shape[1] != questions.cumulant_dim:
            raise ValueError(
                f"cumulant {questions.cumulant_key!r} has shape {cumulants.shape[1:]}, "
                f"questions expect ({questions.cumulant_dim},)"
            )
        observations = dataset.observations

        def tensor(array: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.asarray(array)).to(device)

        self.device = device
        self.images = tensor(observations["image"]) if "image" in observations else None
        self.joints = tensor(np.asarray(observations["joints"], np.float32))
        self.prev_actions = tensor(np.asarray(observations["prev_action"], np.float32))
        self.obs_index = tensor(obs_index)
        self.actions = tensor(dataset.actions[train])
        self.terminated = tensor(dataset.terminated[train].astype(np.float32))
        train_obs = tensor(np.unique(np.concatenate([obs_index, obs_index + 1])))
        self.joint_mean = self.joints[train_obs].mean(0)
        self.joint_std = self.joints[train_obs].std(0).clamp_min(1e-6)
        self.cumulant_std = tensor(cumulants.std(0)).clamp_min(1e-6)
        self.cumulants = tensor(cumulants)
        self.size = len(obs_index)
        self.behaviour_log_probs: torch.Tensor | None = None
        if behaviour == "recorded":
            if "behaviour_log_prob" not in dataset.infos:
                raise ValueError("behaviour 'recorded' needs the dataset's behaviour_log_prob: use 'estimated'")
            # log mu(a_t | s_t) is stored with the step's info, one row after the observation it acted on
            log_probs = np.asarray(dataset.infos["behaviour_log_prob"])[obs_index + 1]
            if not np.all(np.isfinite(log_probs)):
                raise ValueError(
                    f"behaviour 'recorded' needs each action's log-density under the controller that chose it; "
                    f"{int(np.sum(~np.isfinite(log_probs)))} of the {len(log_probs)} training transitions have "
                    "none (an operator's or an unknown controller's actions): use behaviour 'estimated'"
                )
            self.behaviour_log_probs = tensor(log_probs.astype(np.float64))

    def tensor(self, array: np.ndarray) -> torch.Tensor:
        """A numpy draw (indices, uniform actions, priorities) as a tensor on the training's device."""
        return torch.from_numpy(array).to(self.device)

    def states(self, obs: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor, torch.Tensor]:
        # index_select, not images[obs]: the same rows, copied whole (20x faster for a batch of 84 x 84 images)
        images = self.images.index_select(0, obs) if self.images is not None else None
        return images, self.joints[obs], self.prev_actions[obs]


class GVFLearner:
    """Trains a :class:`GVFModel` on an offline dataset, with checkpoints in ``out`` (see the module doc)."""

    def __init__(
        self,
        dataset: OfflineDataset,
        out: Path,
        config: GVFTrainConfig = GVFTrainConfig(),
        questions: GVFQuestions = GVFQuestions(),
        dataset_path: str | None = None,
    ) -> None:
        self.config = config
        self.questions = questions
        self.out = Path(out)
        self.holdout = holdout_episodes(dataset, config.holdout_fraction)
        self.device = torch_device(config.device)
        self.data = _Tensors(dataset, questions, self.holdout, self.device, config.behaviour)
        if config.batch_size > self.data.size:
            raise ValueError(
                f"--batch-size {config.batch_size} is more than the {self.data.size} training transitions of the "
                f"dataset (its {len(self.holdout)} held-out episodes left out): choose at most {self.data.size}"
            )
        episode_of_each_transition = dataset.episode_index[~np.isin(dataset.episode_index, self.holdout)]
        self.controllers = dataset.episode_controllers[episode_of_each_transition]
        self.dataset_info = {
            "path": None if dataset_path is None else str(Path(dataset_path).resolve()),
            "fingerprint": dataset_fingerprint(dataset),
            "transitions": dataset.num_transitions,
            "episodes": dataset.num_episodes,
            "env_kwargs": dataset.env_kwargs if "cfpred_env_kwargs" in dataset.metadata else {},
        }

        torch.manual_seed(config.seed)
        self.rng = np.random.default_rng(config.seed)
        image_size = self.data.images.shape[1] if self.data.images is not None else None
        action_dim = self.data.actions.shape[1]
        network = NetworkConfig(
            image_size=image_size,
            joint_dim=self.data.joints.shape[1],
            action_dim=action_dim,
            num_outputs=questions.cumulant_dim if config.separate_networks else questions.num_outputs,
            hidden_size=config.hidden_size,
            layer_norm=config.layer_norm,
            read_joints=config.read_joints,
        )
        self.model = GVFModel(questions, network, config.separate_networks).to(self.device)
        for net in self.model.gvf_networks:
            net.joint_mean.copy_(self.data.joint_mean)
            net.joint_std.copy_(self.data.joint_std)
        gammas = torch.tensor(questions.output_gammas(), dtype=torch.float32, device=self.device)
        self.gammas = gammas
        self.model.output_scale.copy_(self.data.cumulant_std.repeat(len(questions.gammas)) / (1 - gammas))
        self.target = copy.deepcopy(self.model).requires_grad_(False)
        feature_dim = self.model.state_features(*self.data.states(self.data.obs_index[:1])).shape[1]
        self.discriminator = BehaviourDiscriminator(feature_dim, action_dim, config.hidden_size).to(self.device)
        self.optimiser = torch.optim.Adam(self.model.parameters(), lr=config.learning_rate)
        self.discriminator_optimiser = torch.optim.Adam(
            self.discriminator.parameters(), lr=config.discriminator_learning_rate
        )
        self.tree = SumTree(self.data.size)
        self.tree.set_all(np.ones(self.data.size))
        self.log_eta = -action_dim * math.log(2.0)  # uniform density on [-1, 1]^d
        self.rho_mean = 1.0  # the mean rho over the data at the last refresh: rho_clip's unit
        self.step = 0

    # ------------------------------------------------------------------ rho

    @torch.no_grad()
    def log_rho(self, index: torch.Tensor, features: torch.Tensor | None, prev_actions: torch.Tensor) -> torch.Tensor:
        """log tau(a|s) - log mu(a|s) of the training transitions ``index``: log mu_hat = clamp(logit) + log eta
        (Eq. 8, in log space) from the discriminator, or the recorded log mu (``behaviour="recorded"``)."""
        actions = self.data.actions[index]
        log_tau = self.questions.demon.log_prob(actions, prev_actions)
        if self.data.behaviour_log_probs is not None:
            return log_tau.double() - self.data.behaviour_log_probs[index]
        assert features is not None, "the discriminator's rho needs the state features"
        logits = self.discriminator(features, actions).clamp(-self.config.max_logit, self.config.max_logit)
        return log_tau - (logits + self.log_eta)

    @torch.no_grad()
    def refresh_all_rho(self, chunk: int = 1024) -> None:
        """Recomputes rho for every training transition and rebuilds the sum tree."""
        values = []
        recorded = self.data.behaviour_log_probs is not None  # rho then needs no image features
        for start in range(0, self.data.size, chunk):
            index = torch.arange(start, min(start + chunk, self.data.size), device=self.device)
            obs = self.data.obs_index[index]
            features = None if recorded else self.model.state_features(*self.data.states(obs))
            values.append(self.log_rho(index, features, self.data.prev_actions[obs]))
        rho = self._unclipped(torch.cat(values))
        self.rho_mean = float(rho.mean())
        self.tree.set_all(self._clipped(rho))

    @staticmethod
    def _unclipped(log_rho: torch.Tensor) -> np.ndarray:
        # Clamp log rho to a float64-safe range around 0 (the self-normalisation removes any common offset).
        return np.exp(np.clip(log_rho.double().cpu().numpy(), -300.0, 300.0))

    def _clipped(self, rho: np.ndarray) -> np.ndarray:
        """The priorities of rho: bounded at ``rho_clip`` times the data's mean rho when rho_clip is set."""
        if self.config.rho_clip == 0:
            return rho
        return np.minimum(rho, self.config.rho_clip * self.rho_mean)

    def resampling_summary(self) -> dict[str, Any] | None:
        """How the correction's rho spreads over the training transitions (None without a correction): Kish's
        effective sample size as a fraction of the transitions, each controller's share of the rho mass beside
        its share of the transitions, and the share of the mass on the top 1 % of transitions. It says how few
        transitions the resampling draws from, i.e. how much of the data looks like the demon's."""
        if not self.correcting:
            return None
        priorities = self.tree.priorities
        total = float(priorities.sum())
        top = np.sort(priorities)[::-1][: max(1, len(priorities) // 100)]
        return {
            "effective_sample_size": effective_sample_size(priorities),
            "top_1_percent_mass": float(top.sum()) / total,
            "controllers": {
                str(name): {
                    "transitions": float(np.mean(self.controllers == name)),
                    "rho_mass": float(priorities[self.controllers == name].sum()) / total,
                }
                for name in np.unique(self.controllers)
            },
        }

    @property
    def correcting(self) -> bool:
        """Whether the GVF update uses rho (after the warm-up, unless the correction is ``none``)."""
        return self.config.correction != "none" and self.step >= self.config.discriminator_warmup_steps

    # ------------------------------------------------------------------ updates

    def discriminator_update(self) -> tuple[float, float]:
        """One BCE step on a uniform minibatch; returns (loss, accuracy)."""
        data, batch = self.data, self.config.batch_size
        index = data.tensor(self.rng.integers(0, data.size, batch))
        with torch.no_grad():
            features = self.model.state_features(*data.states(data.obs_index[index]))
        uniform = data.tensor(self.rng.uniform(-1.0, 1.0, (batch, data.actions.shape[1])).astype(np.float32))
        logits = self.discriminator(torch.cat([features, features]), torch.cat([data.actions[index], uniform]))
        labels = torch.cat([torch.ones(batch, device=self.device), torch.zeros(batch, device=self.device)])
        loss = F.binary_cross_entropy_with_logits(logits, labels)
        self.discriminator_optimiser.zero_grad()
        loss.backward()
        self.discriminator_optimiser.step()
        accuracy = ((logits.detach() > 0).float() == labels).float().mean()
        return loss.item(), accuracy.item()

    def _augmented(self, images: torch.Tensor | None) -> torch.Tensor | None:
        """The TD update's images, randomly shifted when ``image_shift`` asks for it (each draw its own)."""
        if images is None or self.config.image_shift == 0:
            return images
        return random_shift(images, self.config.image_shift, self.rng)

    def gvf_update(self) -> dict[str, float]:
        """One TD step with the configured correction; returns scalars for logging."""
        data, config = self.data, self.config
        resample = self.correcting and config.correction == "ir"
        if resample:
            index_np = self.tree.sample(config.batch_size, self.rng)
        else:
            index_np = self.rng.integers(0, data.size, config.batch_size)
        index = data.tensor(index_np)
        obs = data.obs_index[index]
        images, joints, prev_actions = data.states(obs)
        prediction, features = self.model.forward_normalised_with_features(
            self._augmented(images), joints, prev_actions
        )
        with torch.no_grad():
            next_images, next_joints, next_prev_actions = data.states(obs + 1)
            next_value = self.target.forward_normalised(self._augmented(next_images), next_joints, next_prev_actions)
            cumulant = (data.cumulants[index] / data.cumulant_std).repeat(1, len(self.questions.gammas))
            target = (1 - self.gammas) * cumulant + self.gammas * (1 - data.terminated[index, None]) * next_value
        squared_error = ((prediction - target) ** 2).mean(-1)

        scalars: dict[str, float] = {}
        if self.correcting:
            priorities = self._clipped(self._unclipped(self.log_rho(index, features.detach(), prev_actions)))
            self.tree.update(index_np, priorities)  # refresh as the discriminator improves
            rho = data.tensor(priorities / (self.tree.total / data.size)).float()
            if resample:
                rho_bar = float(rho.mean().clamp(max=config.max_rho_bar))
                loss = rho_bar * squared_error.mean()
                scalars["rho_bar"] = rho_bar
            else:
                loss = (rho * squared_error).mean()
        else:
            loss = squared_error.mean()
        self.optimiser.zero_grad()
        loss.backward()
        self.optimiser.step()
        with torch.no_grad():
            for target_param, param in zip(self.target.parameters(), self.model.parameters()):
                target_param.lerp_(param, config.target_update_rate)
        scalars["td_loss"] = squared_error.detach().mean().item()
        return scalars

    # ------------------------------------------------------------------ checkpoints

    def _run_config(self) -> dict[str, Any]:
        return {
            "training": dataclasses.asdict(self.config),
            "dataset": self.dataset_info,
            "holdout_episodes": self.holdout.tolist(),
        }

    def _resume_key(self) -> dict[str, Any]:
        """What a checkpoint must share to be resumed: the run config without the dataset's path, so that
        another spelling of the same dataset (the fingerprint says it is the same) resumes."""
        key = self._run_config()
        return {**key, "dataset": {name: value for name, value in key["dataset"].items() if name != "path"}}

    def save_checkpoint(self) -> None:
        """Writes everything needed to resume, whole."""
        self.out.mkdir(parents=True, exist_ok=True)
        state = {
            "step": self.step,
            "run_config": json.dumps(self._resume_key(), sort_keys=True),
            "model": self.model.state_dict(),
            "target": self.target.state_dict(),
            "discriminator": self.discriminator.state_dict(),
            "optimiser": self.optimiser.state_dict(),
            "discriminator_optimiser": self.discriminator_optimiser.state_dict(),
            "priorities": torch.from_numpy(self.tree.priorities.copy()),
            "rho_mean": self.rho_mean,
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        }
        buffer = io.BytesIO()
        torch.save(state, buffer)
        write_sealed(self.out / CHECKPOINT_FILE, buffer.getvalue())

    def try_resume(self) -> bool:
        """Loads the checkpoint in ``out`` if there is one; refuses one made with another config or dataset."""
        path = self.out / CHECKPOINT_FILE
        if not path.is_file():
            return False
        data = read_sealed(path, ValueError)
        try:
            state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)
        except Exception as error:  # torch, zipfile and pickle raise many types for a damaged file
            raise ValueError(
                f"checkpoint {path} is corrupt ({type(error).__name__}: {error}); remove it to start again"
            ) from error
        if state["run_config"] != json.dumps(self._resume_key(), sort_keys=True):
            raise ValueError(
                f"{path} was made with another training config or dataset; use another --out or the same arguments"
            )
        self.model.load_state_dict(state["model"])
        self.target.load_state_dict(state["target"])
        self.discriminator.load_state_dict(state["discriminator"])
        self.optimiser.load_state_dict(state["optimiser"])
        self.discriminator_optimiser.load_state_dict(state["discriminator_optimiser"])
        self.tree.set_all(state["priorities"].numpy())
        self.rho_mean = float(state["rho_mean"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.step = int(state["step"])
        return True

    # ------------------------------------------------------------------ training loop

    def train(self, progress: bool = True) -> GVFModel:
        """Runs (or resumes) training to ``config.steps``, then saves the model into ``out``."""
        from tqdm import tqdm

        self.try_resume()
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(self.out / "tensorboard"))
        bar = tqdm(total=self.config.steps, initial=self.step, desc="train-gvf", unit="step", disable=not progress)
        use_discriminator = self.config.correction != "none" and self.config.behaviour == "estimated"
        refresh_rho = self.config.correction != "none"
        while self.step < self.config.steps:
            scalars: dict[str, float] = {}
            if use_discriminator:
                scalars["discriminator_loss"], scalars["discriminator_accuracy"] = self.discriminator_update()
            if refresh_rho and (
                self.step == self.config.discriminator_warmup_steps
                or (self.correcting and self.step % self.config.rho_refresh_interval == 0)
            ):
                self.refresh_all_rho()
            scalars.update(self.gvf_update())
            if not all(math.isfinite(value) for value in scalars.values()):
                writer.close()
                raise TrainingDivergedError(
                    f"GVF training diverged at step {self.step} ({scalars}): no model was written; the last "
                    f"checkpoint in {self.out} is from before it (try a smaller learning rate)"
                )
            self.step += 1
            if self.step % self.config.log_interval == 0:
                if self.correcting:
                    scalars["rho_effective_sample_size"] = effective_sample_size(self.tree.priorities)
                for name, value in scalars.items():
                    writer.add_scalar(f"gvf/{name}", value, self.step)
                bar.set_postfix(td=f"{scalars['td_loss']:.4f}")
            if self.step % self.config.checkpoint_interval == 0 or self.step == self.config.steps:
                self.save_checkpoint()
            bar.update(1)
        bar.close()
        writer.close()
        extra_config = {**self._run_config(), "resampling": self.resampling_summary()}
        self.model.cpu()  # saved and used where psi is read: on the CPU, one state per control step
        model_io.save(self.model, self.out, extra_config=extra_config)
        return self.model


def resampling_text(summary: dict[str, Any]) -> str:
    """One line of :meth:`GVFLearner.resampling_summary`: ``"resampling: effective sample size 2.1 % of the
    transitions, the top 1 % carry 0.40 of rho; rho mass pbvs 0.98 (0.52 of the transitions), ..."``."""
    shares = ", ".join(
        f"{name} {share['rho_mass']:.2f} ({share['transitions']:.2f} of the transitions)"
        for name, share in summary["controllers"].items()
    )
    return (
        f"resampling: effective sample size {100 * summary['effective_sample_size']:.1f} % of the transitions, "
        f"the top 1 % carry {summary['top_1_percent_mass']:.2f} of rho; rho mass {shares}"
    )


def train_gvf(
    dataset: OfflineDataset,
    out: Path,
    config: GVFTrainConfig = GVFTrainConfig(),
    questions: GVFQuestions = GVFQuestions(),
    dataset_path: str | None = None,
    progress: bool = True,
) -> GVFModel:
    """Trains (or resumes training of) a GVF model into ``out``; see :class:`GVFLearner`.

    Raises:
        DirectoryLockedError: another process is writing ``out``.
    """
    with directory_lock(out):
        claim_output(Path(out), "gvf")
        return GVFLearner(dataset, out, config, questions, dataset_path).train(progress=progress)
