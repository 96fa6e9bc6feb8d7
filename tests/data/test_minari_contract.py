"""The Minari calls below its public API that cfpred's collection makes (``cfpred.data.collection._assemble``):
this fails, naming the call, when a Minari release changes one, before a collection does."""

from __future__ import annotations

import dataclasses
import inspect

from minari.data_collector import EpisodeBuffer
from minari.dataset.minari_storage import MinariStorage


def _parameters(function: object) -> set[str]:
    return set(inspect.signature(function).parameters)  # type: ignore[arg-type]


def test_the_storage_is_created_with_the_arguments_cfpred_passes() -> None:
    assert {"data_path", "observation_space", "action_space", "env_spec", "jpeg_encoding"} <= _parameters(
        MinariStorage.new
    )


def test_the_episode_buffer_has_the_fields_cfpred_fills() -> None:
    fields = {field.name for field in dataclasses.fields(EpisodeBuffer)}
    assert {"id", "seed", "observations", "actions", "rewards", "terminations", "truncations", "infos"} <= fields


def test_the_storage_updates_cfpred_calls_exist() -> None:
    assert {"episodes"} <= _parameters(MinariStorage.update_episodes)
    assert {"metadatas", "episode_indices"} <= _parameters(MinariStorage.update_episode_metadata)
    assert {"metadata"} <= _parameters(MinariStorage.update_metadata)
