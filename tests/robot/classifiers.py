"""Success classifiers with a fixed answer, for tests of what reads them (the real models, saved as
``cfpred train-representation`` saves them, with a zero weight and a chosen bias)."""

from __future__ import annotations

from pathlib import Path

import torch

from cfpred.representations.model import RepresentationNet, RepresentationNetConfig, save
from cfpred.robot.workcell import SimulatedWorkcell


def constant_classifier(directory: Path, bias: float, seed: int, image_size: int = 84) -> Path:
    """Saves a classifier that always says success (``bias`` > 0) or never (``bias`` < 0) into ``directory``;
    ``seed`` makes its other weights, and so its digest, its own."""
    torch.manual_seed(seed)
    model = RepresentationNet(RepresentationNetConfig(kind="classifier", image_size=image_size))
    with torch.no_grad():
        model.head.weight.zero_()
        model.head.bias.fill_(bias)
    save(model, directory, {})
    return directory


def taught_target_and_pair(root: Path, bias: float) -> tuple[Path, Path]:
    """A target taught on the simulated workcell (``root/target.json``) and a pair of classifiers of the
    same constant answer (``root/classifiers``): success on every image (``bias`` > 0) or on none."""
    workcell = SimulatedWorkcell(seed=0)
    workcell.teach().save(root / "target.json")
    workcell.close()
    for index, name in enumerate(("first", "second")):
        constant_classifier(root / "classifiers" / name, bias=bias, seed=index)
    return root / "target.json", root / "classifiers"
