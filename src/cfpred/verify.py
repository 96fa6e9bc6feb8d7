"""``cfpred verify PATH``: is a dataset, a model or a policy run what was written, bit for bit?

Every file cfpred writes for later use carries a SHA-256 digest recorded beside it: a dataset's episodes
(its metadata), a model's weights (its ``config.json``), a run's final policy (its ``summary.json``) and
every file of its checkpoint (the checkpoint's ``state.json``). Loading checks them; this checks them
without loading anything else, and says which kind of directory it found.
"""

from __future__ import annotations

import json
from pathlib import Path


def directory_kind(path: Path) -> str:
    """``dataset``, ``gvf``, ``representation`` or ``run``, from the files in ``path``.

    Raises:
        ValueError: none of them.
    """
    if (path / "data" / "metadata.json").is_file():
        return "dataset"
    config_file = path / "config.json"
    config = json.loads(config_file.read_text()) if config_file.is_file() else {}
    if "questions" in config:
        return "gvf"
    if "kind" in config.get("network", {}):
        return "representation"
    if "config" in config and "observation_size" in config:
        return "run"
    raise ValueError(
        f"{path} is none of what cfpred writes: a dataset (data/metadata.json), a GVF or representation model "
        "or a policy run (config.json)"
    )


def verify_path(path: Path) -> str:
    """Checks ``path`` against its digests; returns a one-line report.

    Raises:
        ValueError: the directory is not cfpred's, or a file does not match its digest (the message says
            which); ``cfpred.data.DatasetError``, ``GVFModelError`` and ``RepresentationError`` are ValueErrors.
        FileNotFoundError: a file the directory needs is missing.
    """
    kind = directory_kind(Path(path))
    if kind == "dataset":
        from cfpred.data import load_dataset

        dataset = load_dataset(path)
        return (
            f"dataset {path}: {dataset.num_episodes} episodes, {dataset.num_transitions} transitions, "
            "every episode matches its digest and every value is finite"
        )
    if kind == "gvf":
        from cfpred.gvf import load

        load(path)
        return f"GVF model {path}: its weights match their digest"
    if kind == "representation":
        from cfpred.representations.model import load as load_representation

        _, config = load_representation(path)
        return f"{config['network']['kind']} model {path}: its weights match their digest"
    from cfpred.rl.train import check_checkpoint, check_finished_run

    checked = []
    if (Path(path) / "summary.json").is_file():
        check_finished_run(Path(path))
        checked.append("its policy matches its digest")
    checkpoint = Path(path) / "checkpoint"
    if (checkpoint / "state.json").is_file():
        state = json.loads((checkpoint / "state.json").read_text())
        check_checkpoint(checkpoint, state)
        checked.append(f"its checkpoint at step {state['steps']} matches its digests")
    if not checked:
        raise FileNotFoundError(f"policy run {path} has neither a final policy nor a checkpoint yet")
    return f"policy run {path}: " + " and ".join(checked)
