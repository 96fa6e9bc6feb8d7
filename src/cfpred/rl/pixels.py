"""The end-to-end baseline's learner: SAC or CrossQ whose actor and critics read the image through a CNN
encoder trained by the RL losses alone (the paper's "end-to-end" representation of Fig. 4A).

The policy's observation is one flat vector, ``[pixels, F_t]``: the image's ``side x side x 3`` values in
[0, 1] first (:class:`cfpred.rl.states.EndToEndState`), then what the state wrapper appends. Each network
starts with a :class:`PixelEncoder` that maps the pixels to :data:`ENCODER_FEATURES` values (the size of the
other representations, as the paper's baselines) and passes them on with the rest of the vector; the actor
has its own encoder, trained by the actor loss, and the two critics share one, trained by the critic loss
(as DrQ, Kostrikov et al. 2020, shares the critics' encoder). Nothing is pre-trained.

Every gradient step first shifts each image of its batch (and of the next states) by its own random offset
of up to ``pixel_shift`` pixels (``PolicyTrainConfig.pixel_shift``), DrQ's augmentation (Kostrikov et al.
2020), which that paper found to be what lets SAC learn from pixels; the offsets come from the agent's own
JAX key, so training stays deterministic and resumable. Without it, and with CrossQ (no target networks),
the first Fig. 4A end-to-end runs did not learn and did not stay stable: no insertion in their first 9k to
10k steps, seed 0's critic loss rising from about 2 to 190 by step 10k, seed 1's networks NaN near step
8,900 (``docs/fig4.md``).

SBX runs a call's gradient steps inside one compiled ``jax.lax.fori_loop``; on XLA's CPU backend the
convolutions inside that loop body run many times slower than outside it (jax/jaxlib 0.10.2): a gradient
step at 28 x 28, batch 128, takes 598 ms in SBX's loop against 34.4 ms when :class:`PixelCrossQ` calls
SBX's compiled critic and actor updates from a Python loop (``benchmarks/pixel_speed.py``). Compiling the
unrolled steps as one function was slow too, so the loop stays in Python: SBX's CrossQ and SAC, step for
step (with no shift, exactly SBX's updates).
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any, ClassVar

import flax.linen as nn
import jax
import jax.numpy as jnp
from sbx import SAC, CrossQ

ENCODER_FEATURES = 24
"""The encoder's output size: psi's (4 horizons x 6 pose components), as the paper's baselines."""
ENCODER_CHANNELS = (16, 32, 32)
"""Channels of the encoder's 3 x 3, stride-2 convolutions (32 x 32 -> 16 -> 8 -> 4)."""


@functools.partial(jax.jit, static_argnames=("side", "pad"))
def shift_pixels(observations: jax.Array, key: jax.Array, side: int, pad: int) -> jax.Array:
    """``observations`` (batch, side * side * 3 + rest) with each leading image shifted by its own offset of
    up to ``pad`` pixels (edge pixels repeated, then a crop back to ``side``); the rest unchanged."""
    size = side * side * 3
    images = observations[:, :size].reshape((-1, side, side, 3))
    padded = jnp.pad(images, ((0, 0), (pad, pad), (pad, pad), (0, 0)), mode="edge")
    offsets = jax.random.randint(key, (images.shape[0], 2), 0, 2 * pad + 1)

    def crop(image: jax.Array, offset: jax.Array) -> jax.Array:
        return jax.lax.dynamic_slice(image, (offset[0], offset[1], 0), (side, side, 3))

    shifted = jax.vmap(crop)(padded, offsets).reshape((images.shape[0], size))
    return jnp.concatenate([shifted, observations[:, size:]], axis=1)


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


def pixel_policy_kwargs(algorithm: type[SAC | CrossQ], side: int) -> dict[str, type[nn.Module]]:
    """``policy_kwargs`` that put a :class:`PixelEncoder` in front of ``algorithm``'s actor and critics."""
    parameters = inspect.signature(algorithm.policy_aliases["MlpPolicy"].__init__).parameters
    return {name: with_pixel_encoder(parameters[name].default, side) for name in ("actor_class", "vector_critic_class")}


class _PixelUpdates:
    """SBX's ``_train`` as a Python loop of its compiled updates (the module docstring), each step's images
    shifted as DrQ does: ``pixel_side`` and ``pixel_shift`` are set per agent class by
    :func:`pixel_agent_class`; a shift of 0 leaves the batches as they are, and the updates are SBX's."""

    pixel_side: ClassVar[int] = 0
    pixel_shift: ClassVar[int] = 0
    update_critic: Any
    update_actor_and_temperature: Any

    @classmethod
    def _shifted(cls, key: jax.Array, observations: jax.Array, next_observations: jax.Array) -> tuple[Any, ...]:
        """``key`` advanced, and the two batches with their images shifted."""
        if cls.pixel_shift == 0:
            return key, observations, next_observations
        key, current, following = jax.random.split(key, 3)
        return (
            key,
            shift_pixels(observations, current, cls.pixel_side, cls.pixel_shift),
            shift_pixels(next_observations, following, cls.pixel_side, cls.pixel_shift),
        )

    @classmethod
    def _unrolled(
        cls,
        after_critic: Callable[[Any], Any],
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
        """``gradient_steps`` critic updates, each followed by ``after_critic`` on the critics' state (SAC's
        Polyak step) and, every ``policy_delay``, an actor and temperature update: SBX's order and keys."""
        batch_size = data.observations.shape[0] // gradient_steps
        actor_loss = ent_coef_loss = jnp.array(0.0)
        for step in range(gradient_steps):
            batch = [field[step * batch_size : (step + 1) * batch_size] for field in data]
            observations, actions, next_observations, dones, rewards, discounts = batch
            key, observations, next_observations = cls._shifted(key, observations, next_observations)
            qf_state, (qf_loss, ent_coef_value), key = cls.update_critic(
                actor_state, qf_state, ent_coef_state, observations, actions, next_observations, rewards, dones,
                discounts, key,
            )  # fmt: skip
            qf_state = after_critic(qf_state)
            if (policy_delay_offset + step) % policy_delay == 0:
                actor_state, qf_state, ent_coef_state, actor_loss, ent_coef_loss, key = (
                    cls.update_actor_and_temperature(
                        actor_state, qf_state, ent_coef_state, observations, target_entropy, key
                    )
                )
        return qf_state, actor_state, ent_coef_state, key, (actor_loss, qf_loss, ent_coef_loss, ent_coef_value)


class PixelCrossQ(_PixelUpdates, CrossQ):
    """SBX's CrossQ with its gradient steps in a Python loop (see the module's docstring): for pixels."""

    @classmethod
    def _train(cls, *arguments: Any) -> tuple[Any, ...]:  # type: ignore[override]
        """SBX's ``CrossQ._train`` (its arguments: target entropy, gradient steps, data, ...), unrolled."""
        return cls._unrolled(lambda qf_state: qf_state, *arguments)


class PixelSAC(_PixelUpdates, SAC):
    """SBX's SAC (target networks, Polyak-averaged) with its gradient steps in a Python loop: for pixels."""

    @classmethod
    def _train(cls, tau: float, *arguments: Any) -> tuple[Any, ...]:  # type: ignore[override]
        """SBX's ``SAC._train`` (its arguments: tau, then CrossQ's), unrolled."""
        return cls._unrolled(lambda qf_state: cls.soft_update(tau, qf_state), *arguments)


PIXEL_LEARNERS: dict[str, type[PixelCrossQ | PixelSAC]] = {"crossq": PixelCrossQ, "sac": PixelSAC}
"""The learners that can read pixels, by ``--algo``."""


def pixel_agent_class(algo: str, side: int, shift: int) -> type[PixelCrossQ | PixelSAC]:
    """The pixel learner ``algo`` whose updates shift ``side``-pixel images by up to ``shift`` pixels.

    Raises:
        ValueError: an algorithm without a pixel learner, or a shift that is negative or not below the side.
    """
    if algo not in PIXEL_LEARNERS:
        raise ValueError(
            f"pixel observations train with {' or '.join(PIXEL_LEARNERS)} (cfpred.rl.pixels), not {algo!r}"
        )
    if not 0 <= shift < side:
        raise ValueError(f"the pixel shift must be in [0, {side}), got {shift}")
    base = PIXEL_LEARNERS[algo]
    return type(base.__name__, (base,), {"pixel_side": side, "pixel_shift": shift, "__doc__": base.__doc__})
