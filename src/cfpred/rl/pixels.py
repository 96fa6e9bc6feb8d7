"""The end-to-end baseline's learner: CrossQ whose actor and critics read the image through a CNN encoder
trained by the RL losses alone (the paper's "end-to-end" representation of Fig. 4A).

The policy's observation is one flat vector, ``[pixels, F_t]``: the image's ``side x side x 3`` values in
[0, 1] first (:class:`cfpred.rl.states.EndToEndState`), then what the state wrapper appends. Each network
starts with a :class:`PixelEncoder` that maps the pixels to :data:`ENCODER_FEATURES` values (the size of the
other representations, as the paper's baselines) and passes them on with the rest of the vector; the actor
has its own encoder, trained by the actor loss, and the two critics share one, trained by the critic loss
(as DrQ, Kostrikov et al. 2020, shares the critics' encoder). Nothing is pre-trained.

SBX runs a call's gradient steps inside one compiled ``jax.lax.fori_loop``; on XLA's CPU backend the
convolutions inside that loop body run many times slower than outside it (jax/jaxlib 0.10.2): a gradient
step at 28 x 28, batch 128, takes 598 ms in SBX's loop against 34.4 ms when :class:`PixelCrossQ` calls
SBX's compiled critic and actor updates from a Python loop (``benchmarks/pixel_speed.py``). Compiling the
unrolled steps as one function was slow too, so the loop stays in Python: SBX's CrossQ, step for step.
"""

from __future__ import annotations

import inspect
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
from sbx import CrossQ

ENCODER_FEATURES = 24
"""The encoder's output size: psi's (4 horizons x 6 pose components), as the paper's baselines."""
ENCODER_CHANNELS = (16, 32, 32)
"""Channels of the encoder's 3 x 3, stride-2 convolutions (32 x 32 -> 16 -> 8 -> 4)."""


class PixelEncoder(nn.Module):
    """Strided convolutions, a dense layer, layer norm and tanh: pixels to :data:`ENCODER_FEATURES` values.

    Attributes:
        side: The image side (the pixels are ``side x side x 3`` values, channel last, flattened).
    """

    side: int

    @nn.compact
    def __call__(self, pixels: jax.Array) -> jax.Array:
        """Features of a batch of flattened images, shape ``(batch, side * side * 3)``."""
        x = pixels.reshape((-1, self.side, self.side, 3))
        for channels in ENCODER_CHANNELS:
            x = nn.relu(nn.Conv(channels, (3, 3), strides=2)(x))
        x = nn.Dense(ENCODER_FEATURES)(x.reshape((x.shape[0], -1)))
        return jnp.tanh(nn.LayerNorm()(x))


def with_pixel_encoder(network: type[nn.Module], side: int) -> type[nn.Module]:
    """``network`` (an SBX actor or vector critic) that first encodes the observation's leading pixels.

    The subclass keeps ``network``'s fields and call signature, so SBX's policy builds and applies it as
    its own; its parameters gain a ``PixelEncoder_0`` entry.
    """
    pixels = side * side * 3

    class Encoded(network):  # type: ignore[misc, valid-type]
        @nn.compact
        def __call__(self, observation: jax.Array, *args: Any, **kwargs: Any) -> Any:
            features = PixelEncoder(side)(observation[..., :pixels])
            return super().__call__(jnp.concatenate([features, observation[..., pixels:]], -1), *args, **kwargs)

    Encoded.__name__ = Encoded.__qualname__ = f"Pixel{network.__name__}"
    return Encoded


def pixel_policy_kwargs(side: int) -> dict[str, type[nn.Module]]:
    """``policy_kwargs`` that put a :class:`PixelEncoder` in front of CrossQ's actor and critics."""
    parameters = inspect.signature(PixelCrossQ.policy_aliases["MlpPolicy"].__init__).parameters
    return {name: with_pixel_encoder(parameters[name].default, side) for name in ("actor_class", "vector_critic_class")}


class PixelCrossQ(CrossQ):
    """SBX's CrossQ with its gradient steps in a Python loop (see the module's docstring): for pixels."""

    @classmethod
    def _train(  # type: ignore[override]
        cls,
        target_entropy: Any,
        gradient_steps: int,
        data: Any,
        policy_delay: int,
        policy_delay_offset: int,
        qf_state: Any,
        actor_state: Any,
        ent_coef_state: Any,
        key: jax.Array,
    ) -> tuple[Any, ...]:
        """SBX's ``CrossQ._train`` as a Python loop of its compiled updates: the same updates, order and keys."""
        batch_size = data.observations.shape[0] // gradient_steps
        actor_loss = ent_coef_loss = jnp.array(0.0)
        for step in range(gradient_steps):
            batch = [field[step * batch_size : (step + 1) * batch_size] for field in data]
            observations, actions, next_observations, dones, rewards, discounts = batch
            qf_state, (qf_loss, ent_coef_value), key = cls.update_critic(
                actor_state, qf_state, ent_coef_state, observations, actions, next_observations, rewards, dones,
                discounts, key,
            )  # fmt: skip
            if (policy_delay_offset + step) % policy_delay == 0:
                actor_state, qf_state, ent_coef_state, actor_loss, ent_coef_loss, key = (
                    cls.update_actor_and_temperature(
                        actor_state, qf_state, ent_coef_state, observations, target_entropy, key
                    )
                )
        return qf_state, actor_state, ent_coef_state, key, (actor_loss, qf_loss, ent_coef_loss, ent_coef_value)
