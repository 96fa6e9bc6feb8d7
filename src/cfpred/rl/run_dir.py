"""A ``train-policy`` run directory: its files' names, the one writer and the one typed reader of its logs,
the checks of its checkpoints and of a finished run, and the run's identity (what decides its results).

A run directory holds:

| file | what |
|------|------|
| config.json | the full run config: state, reward, GVF model path and hash, env config, agent settings, seed |
| episodes.csv | one row per training episode: step, success, return, length, success rate of the last 100 |
| eval.csv | periodic deterministic evaluation: step, success rate, mean return |
| tensorboard/ | the agent's losses plus rollout/success_rate_100 and eval/success_rate |
| checkpoint/ | what ``--resume`` continues from (below) |
| policy.msgpack, summary.json | the final actor and the figures (``final_success_rate_100``, ``steps_to_80`` ...) |
| manifest.json | the run's kind and its files' digests (:mod:`cfpred.manifest`): the config's, then all once finished |

A checkpoint holds the learner's ``learner.msgpack``, ``replay_buffer.pkl`` and ``numpy_rng.pkl``, the
loop's ``actor.msgpack`` and ``state.json`` (with ``parallel``, also ``outstanding.json``), the logs as of its
step, the actor of each evaluation so far (``policy_at_STEP.msgpack``: :func:`kept_policy` chooses among them),
and its own ``manifest.json``, written last: a checkpoint without one is incomplete. A run on the
simulated workcell (``robot="simulated"``) also logs ``inserted`` and ``insertion_depth_mm`` per episode and
``final_inserted_rate_100``: the simulator's ground truth at the episode's end, beside the success its
detector (the classifier pair) called, which is what the run learns from. Every robot run logs
``robot_seconds`` (the robot time so far) and ``ended_by`` (``success``, ``torque stop, joint N``,
``workspace stop``, ``reflex`` or ``time limit``); a run on the Franka also its control loop's ``overruns``
(periods that ended late) and ``loop_hz`` in the episode, and ``frame_age_ms`` (its oldest image against the
state read with it); a run with an operator's input device
(``intervention``) the steps of each episode whose action was the operator's (``interventions``).
A robot run evaluates on its one robot, so an evaluation that falls due mid-episode waits for that training
episode to end (eval.csv's step says when it ran).

Every reader of a run's logs goes through :func:`read_episodes` and :func:`read_evaluations` (typed rows:
booleans are booleans, a column a run does not log is None), so that a new column is added here once.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Any, Literal, get_args

from cfpred.files import sha256_of, write_csv
from cfpred.manifest import MANIFEST_FILE, ManifestError, check_manifest, read_manifest
from cfpred.rl.config import PolicyTrainConfig

CONFIG_FILE, SUMMARY_FILE, POLICY_FILE = "config.json", "summary.json", "policy.msgpack"
EPISODES_FILE, EVAL_FILE = "episodes.csv", "eval.csv"
CHECKPOINT_DIR = "checkpoint"
SUCCESS_WINDOW = 100
"""Episodes in ``success_rate_100``, the rate the run's figures are read from."""


class RunFileError(ValueError):
    """A run's log is not one a ``train-policy`` run writes (a column unknown, missing or unreadable)."""


def _flag(text: str) -> bool:
    if text not in ("True", "False"):
        raise ValueError(f"expected True or False, got {text!r}")
    return text == "True"


@dataclasses.dataclass(frozen=True)
class EpisodeRow:
    """One finished training episode, as ``episodes.csv`` logs it (the optional columns are None on runs that
    do not log them: robot runs only, or runs from before a column was added)."""

    step: int
    """Online steps so far, this episode's included."""
    episode: int
    """The episode's number, from 1."""
    success: bool
    """Whether it ended in success (as the run's detector called it)."""
    episode_return: float
    """Its undiscounted return (the ``return`` column)."""
    length: int
    """Its steps."""
    success_rate_100: float
    """The success rate of the last :data:`SUCCESS_WINDOW` episodes (of fewer, before there are that many)."""
    grasp_randomized: bool | None = None
    """With a grasp schedule: whether the episode's grasp was drawn from the env's ranges."""
    robot_seconds: float | None = None
    """A robot run's robot time so far (s)."""
    ended_by: str | None = None
    """A robot run's: what ended it (success, torque stop, joint N, workspace stop, reflex, time limit, overruled)."""
    review: str | None = None
    """With operator review: the reviewer's answer to a success call (confirmed, overruled); with the success
    key, missed (the operator called a success the pair did not); else None."""
    call_confidence: float | None = None
    """A robot run's episode that ended at a call of the classifier pair (confirmed, overruled or unreviewed):
    the pair's least confidence in it over the call's frames (the smaller of its two probabilities); None for
    the other episodes. What a review of the doubtful calls only would have asked (``experiment
    protocol-report``)."""
    slot_shift_mm: float | None = None
    """With ``slot_shift``: how far the slot stood from where the target was taught (mm)."""
    overruns: int | None = None
    """On the Franka: control periods of the episode that ended late."""
    loop_hz: float | None = None
    """On the Franka: the control loop's rate over the episode."""
    frame_age_ms: float | None = None
    """On the Franka: the oldest image of the episode against the state read with it (ms; the env refuses
    more than ``MAX_FRAME_AGE``)."""
    inserted: bool | None = None
    """On the simulated workcell: whether the simulator's peg was inserted at the end (the ground truth)."""
    insertion_depth_mm: float | None = None
    """On the simulated workcell: the peg tip's depth in the hole at the end (mm)."""
    interventions: int | None = None
    """With an operator's input device (``intervention``): the episode's steps whose action was the operator's."""


@dataclasses.dataclass(frozen=True)
class EvalRow:
    """One periodic deterministic evaluation, as ``eval.csv`` logs it."""

    step: int
    success_rate: float
    mean_return: float


_COLUMN_OF = {"episode_return": "return"}
"""CSV column names that are not their field's name (``return`` is a Python keyword)."""


def _parsers(row_type: type) -> dict[str, tuple[str, Any, bool]]:
    """Each CSV column of ``row_type``: its field, its parser and whether the column is required."""
    parse = {"int": int, "float": float, "bool": _flag, "str": str}
    columns = {}
    for field in dataclasses.fields(row_type):
        kind = str(field.type).split(" | ")[0]
        columns[_COLUMN_OF.get(field.name, field.name)] = (
            field.name,
            parse[kind],
            field.default is dataclasses.MISSING,
        )
    return columns


def _read_rows(path: Path, row_type: type) -> list[Any]:
    """The rows of a log at ``path`` as ``row_type``; none when the file does not exist yet (a run that has
    just started).

    Raises:
        RunFileError: a column is unknown or missing, or a value does not parse.
    """
    if not path.is_file():
        return []
    columns = _parsers(row_type)
    with open(path, newline="") as file:
        reader = csv.DictReader(file)
        header = reader.fieldnames or []
        unknown = sorted(set(header) - set(columns))
        missing = sorted(name for name, (_, _, required) in columns.items() if required and name not in header)
        if unknown or missing:
            raise RunFileError(
                f"{path} is not a train-policy log: "
                + "; ".join(
                    [f"unknown columns {unknown}"] * bool(unknown) + [f"missing columns {missing}"] * bool(missing)
                )
                + f" (a run writes {sorted(columns)})"
            )
        rows = []
        for number, raw in enumerate(reader, start=2):
            values = {}
            for column, text in raw.items():
                field, parse, required = columns[column]
                try:
                    values[field] = None if text == "" and not required else parse(text)
                except (TypeError, ValueError) as error:
                    raise RunFileError(f"{path} line {number}, column {column!r}: {error}") from None
            rows.append(row_type(**values))
    return rows


def read_episodes(run_dir: Path) -> list[EpisodeRow]:
    """The training episodes ``run_dir/episodes.csv`` logs (none before the first one ends).

    Raises:
        RunFileError: the file is not a train-policy log.
    """
    return _read_rows(Path(run_dir) / EPISODES_FILE, EpisodeRow)


def read_evaluations(run_dir: Path) -> list[EvalRow]:
    """The evaluations ``run_dir/eval.csv`` logs (none before the first one).

    Raises:
        RunFileError: the file is not a train-policy log.
    """
    return _read_rows(Path(run_dir) / EVAL_FILE, EvalRow)


KeptPolicy = Literal["final", "best-evaluated"]
"""Which of a finished run's policies is kept, to deploy and to test: ``final``, the actor at its last step (the
paper's); ``best-evaluated``, the actor of its best deterministic evaluation (:func:`best_evaluation`), which on
a robot the run's own success detector judged, so it needs no ground truth."""
KEPT_POLICIES: tuple[KeptPolicy, ...] = get_args(KeptPolicy)


def evaluated_policy_file(step: int) -> str:
    """The checkpoint's file of the actor evaluated at ``step`` (``policy_at_0010086.msgpack``)."""
    return f"policy_at_{step:07d}.msgpack"


def best_evaluation(evaluations: list[EvalRow]) -> EvalRow:
    """The evaluation with the highest success rate, of those the highest mean return, of those the latest.

    A late policy is not always a run's best (a policy drifts under its own updates, and a drawn grasp can
    catch it on the wrong side of a change); the mean return tells apart evaluations of equal success, as
    SB3's ``EvalCallback`` keeps its best model by the mean reward.

    Raises:
        ValueError: no evaluations.
    """
    if not evaluations:
        raise ValueError("the run has no evaluations to choose a policy from")
    return max(evaluations, key=lambda row: (row.success_rate, row.mean_return, row.step))


def kept_policy_step(run_dir: Path, kept: KeptPolicy) -> int:
    """The step a finished run's ``kept`` policy was taken at: its last for ``final``, its best evaluation's
    (:func:`best_evaluation`) for ``best-evaluated``.

    Raises:
        ValueError: an unknown ``kept``.
    """
    run_dir = Path(run_dir)
    if kept not in KEPT_POLICIES:
        raise ValueError(f"the kept policy must be one of {', '.join(KEPT_POLICIES)}, got {kept!r}")
    if kept == "final":
        return int(json.loads((run_dir / SUMMARY_FILE).read_text())["steps"])
    return best_evaluation(read_evaluations(run_dir)).step


def kept_policy(run_dir: Path, kept: KeptPolicy) -> tuple[bytes, int]:
    """The actor (its bytes, for :func:`cfpred.rl.agents.set_actor`) of a finished run's ``kept`` policy and
    the step it was taken at (:func:`kept_policy_step`); the caller checks the run first
    (:func:`check_finished_run`).

    Raises:
        ValueError: an unknown ``kept``, or ``best-evaluated`` on a run whose checkpoint lacks its best
            evaluation's actor (a run trained before cfpred kept them).
    """
    run_dir = Path(run_dir)
    step = kept_policy_step(run_dir, kept)
    if kept == "final":
        return (run_dir / POLICY_FILE).read_bytes(), step
    path = run_dir / CHECKPOINT_DIR / evaluated_policy_file(step)
    if not path.is_file():
        raise ValueError(
            f"{run_dir} does not keep the actor of its best evaluation (step {step}): it was trained before "
            "cfpred kept each evaluation's actor; keep its final policy, or train it again"
        )
    return path.read_bytes(), step


def read_run_config(run_dir: Path) -> PolicyTrainConfig:
    """The settings a run's ``config.json`` stores (check the run first: :func:`check_finished_run`)."""
    return PolicyTrainConfig(**json.loads((Path(run_dir) / CONFIG_FILE).read_text())["config"])


_PLACEMENT_FIELDS = ("learner_address", "live_view")
"""Config fields that say where a run computes or where the operator watches it, not what it computes: left
out of its identity (a run resumes with another learner address or live-view port)."""
_PATH_FIELDS = ("gvf", "prior_data", "state_model")
"""Config fields that name inputs by path: compared resolved, so that ``runs/gvf`` and its absolute
spelling are one input (the GVF's and the state model's contents are compared by their hashes)."""


def _config_defaults() -> dict[str, Any]:
    """Every ``PolicyTrainConfig`` field's default, as its JSON reads back."""
    defaults = {
        field.name: field.default if field.default is not dataclasses.MISSING else field.default_factory()  # type: ignore[operator]
        for field in dataclasses.fields(PolicyTrainConfig)
    }
    return json.loads(json.dumps(defaults))


def comparable_config(run_config: dict[str, Any]) -> dict[str, Any]:
    """A run config with its input paths resolved, the fields added since it was written at their defaults
    and where it computes left out: what two spellings of one run, or one run before and after a new
    setting, have in common."""
    config = {**_config_defaults(), **run_config["config"]}
    for name in _PLACEMENT_FIELDS:
        config.pop(name, None)
    for name in _PATH_FIELDS:
        if config.get(name):
            config[name] = str(Path(config[name]).resolve())
    return {**run_config, "config": config}


_LENGTH_FIELDS = ("steps", "continued_at")
"""The fields a resumed run may change: how far it goes, and where it had ended before (see
:func:`resumed_config`)."""


def resumed_config(
    run_dir: Path,
    saved: dict[str, Any],
    wanted: dict[str, Any],
    config: PolicyTrainConfig,
    checkpoint_steps: int | None,
) -> PolicyTrainConfig:
    """The configuration the run in ``run_dir`` goes on under when it is resumed with ``config``.

    ``saved`` is the run's ``config.json``, ``wanted`` the run config ``config`` makes, ``checkpoint_steps``
    the steps of the checkpoint it resumes from (None: none yet). Nothing before a run's end depends on its
    length, so ``--steps`` may change: from a checkpoint before the saved end the run is the one that goes to
    the new length at once; from the checkpoint a finished run took at its end (its last episode cut there,
    its policy evaluated) it is that run continued, ``continued_at`` gaining the end.

    Raises:
        ValueError: ``config`` differs from the saved run in anything else, or would end it before its
            checkpoint; the message names what.
    """
    saved_config, wanted_config = comparable_config(saved), comparable_config(json.loads(json.dumps(wanted)))

    def without_length(run_config: dict[str, Any]) -> dict[str, Any]:
        return {**run_config, "config": {k: v for k, v in run_config["config"].items() if k not in _LENGTH_FIELDS}}

    if without_length(saved_config) != without_length(wanted_config):
        differing = sorted(
            k
            for k, v in wanted_config["config"].items()
            if k not in _LENGTH_FIELDS and saved_config["config"].get(k) != v
        )
        raise ValueError(
            f"{run_dir} holds a run of another configuration (it differs in {differing or 'its inputs'}); "
            "use another --out"
        )
    saved_steps, ended_at = saved_config["config"]["steps"], tuple(saved_config["config"]["continued_at"])
    if checkpoint_steps is not None and config.steps < checkpoint_steps:
        raise ValueError(
            f"{run_dir} holds a run whose checkpoint is at step {checkpoint_steps}: --steps {config.steps} would "
            f"end it before that; give {checkpoint_steps} or more"
        )
    if checkpoint_steps is not None and checkpoint_steps >= saved_steps and config.steps > saved_steps:
        ended_at = (*ended_at, saved_steps)
    if config.continued_at not in ((), ended_at):
        raise ValueError(
            f"{run_dir} holds a run continued at steps {list(ended_at)}, not {list(config.continued_at)}: leave "
            "continued_at out, the trainer sets it from the run"
        )
    return dataclasses.replace(config, continued_at=ended_at)


def input_provenance(config: PolicyTrainConfig) -> dict[str, Any]:
    """What a run's inputs hold, beside their paths: the GVF's model hash and questions and the state model's
    hash, so that a resumed (or reused) run refuses a retrained GVF or representation."""
    from cfpred.gvf.model import read_config as read_gvf_config  # torch: only for a run with a GVF

    provenance: dict[str, Any] = {}
    if config.gvf_dir:
        provenance["gvf_config"] = read_gvf_config(config.gvf_dir)["questions"]  # checked against its manifest
        provenance["gvf_model_hash"] = sha256_of(config.gvf_dir / "model.pt")[:16]
    if config.state_model:
        provenance["state_model_hash"] = sha256_of(Path(config.state_model) / "model.pt")[:16]
    return provenance


def run_identity(config: PolicyTrainConfig) -> dict[str, Any]:
    """What decides the run that ``config`` makes, as :func:`describes_run` compares it: the settings (paths
    resolved, every field) and the contents of the inputs (:func:`input_provenance`)."""
    return comparable_config({"config": json.loads(json.dumps(dataclasses.asdict(config))), **input_provenance(config)})


def describes_run(run_config: dict[str, Any], identity: dict[str, Any]) -> bool:
    """Whether a run's stored ``config.json`` (``run_config``) is the run of ``identity`` (:func:`run_identity`):
    the same settings (fields added since it was written at their defaults) on inputs of the same contents.

    Training is deterministic in its seed, so such a run's results are the ones a new run would give: a
    Fig. 4 panel takes an arm that another panel already ran from there.
    """
    saved = comparable_config(run_config)
    return all(saved.get(key) == value for key, value in identity.items())


def steps_to(threshold: float, episodes: list[dict[str, Any]]) -> int | None:
    """First step at which the success rate of the last 100 episodes reaches ``threshold`` (100 episodes
    needed), in the trainer's episode rows."""
    for row in episodes:
        if row["episode"] >= SUCCESS_WINDOW and row["success_rate_100"] >= threshold:
            return int(row["step"])
    return None


FINISHED_RUN_FILES = (CONFIG_FILE, POLICY_FILE, SUMMARY_FILE, f"{CHECKPOINT_DIR}/{MANIFEST_FILE}")
"""The files a finished run's manifest lists, besides the logs its checkpoint holds (:data:`LOG_FILES`, none
before the first episode ends)."""
VIDEOS_DIR = "videos"
"""The run's episode videos (``--video-every``), one GIF per recorded training episode."""
LOG_FILES = (EPISODES_FILE, EVAL_FILE)
"""The run's logs, written from the episode and evaluation rows at every checkpoint (and into it)."""


def write_logs(directory: Path, episodes: list[dict[str, Any]], evaluations: list[dict[str, Any]]) -> None:
    """``episodes.csv`` and ``eval.csv`` of the rows into ``directory`` (none for no rows).

    Raises:
        ValueError: a row holds a column that :class:`EpisodeRow` or :class:`EvalRow` does not read.
    """
    for name, rows, row_type in ((EPISODES_FILE, episodes, EpisodeRow), (EVAL_FILE, evaluations, EvalRow)):
        unknown = sorted({key for row in rows for key in row} - set(_parsers(row_type)))
        if unknown:
            raise ValueError(f"{name}: columns {unknown} are not {row_type.__name__}'s: add them there first")
        write_csv(directory / name, rows)


def complete_checkpoint(run_dir: Path) -> Path | None:
    """A run's newest complete checkpoint directory: ``checkpoint``, else a ``checkpoint.old`` that a kill
    left while the next one was moved in; complete means it has its manifest, which is written last."""
    for directory in (run_dir / CHECKPOINT_DIR, run_dir / f"{CHECKPOINT_DIR}.old"):
        if (directory / MANIFEST_FILE).is_file():
            return directory
    return None


def check_checkpoint(directory: Path) -> dict[str, Any]:
    """Checks every file of a checkpoint against its manifest; returns its ``state.json``.

    Raises:
        ManifestError: a file is missing, damaged or was edited, or the checkpoint has no manifest.
    """
    check_manifest(directory, "checkpoint", required=("state.json", "actor.msgpack"))
    return json.loads((directory / "state.json").read_text())


def check_unfinished_logs(run_dir: Path) -> None:
    """Checks that an unfinished run's logs are the ones its newest checkpoint (or the one before, which a
    kill between the two writes leaves) wrote: ``--resume`` rewrites them from the checkpoint.

    Raises:
        ManifestError: a log matches neither checkpoint.
    """
    checkpoints = [
        d for d in (run_dir / CHECKPOINT_DIR, run_dir / f"{CHECKPOINT_DIR}.old") if (d / MANIFEST_FILE).is_file()
    ]
    for name in LOG_FILES:
        found = sha256_of(run_dir / name) if (run_dir / name).is_file() else None
        recorded = [read_manifest(d)["files"].get(name) for d in checkpoints]  # type: ignore[index]
        if checkpoints and found not in recorded:
            raise ManifestError(
                f"{run_dir / name} is not the log its checkpoint wrote: it was damaged or edited "
                "(`cfpred train-policy --resume` writes it again from the checkpoint)"
            )


def check_finished_run(run_dir: Path) -> None:
    """Checks that a run was trained to the end and that its files (config, logs, policy, summary and
    checkpoint) are the ones it wrote.

    Raises:
        FileNotFoundError: the run has not been trained to the end.
        ManifestError: a file does not match the run's manifest.
    """
    manifest = read_manifest(run_dir)
    if manifest is None or not manifest["finished"]:
        raise FileNotFoundError(
            f"{run_dir} is not a finished run: train it to the end with `cfpred train-policy` first"
        )
    checkpoint = read_manifest(run_dir / CHECKPOINT_DIR)
    logs = [name for name in LOG_FILES if checkpoint is not None and name in checkpoint["files"]]
    check_manifest(run_dir, "run", required=[*FINISHED_RUN_FILES, *logs])
    check_checkpoint(run_dir / CHECKPOINT_DIR)


def finished_summary(run_dir: Path) -> dict[str, Any] | None:
    """The summary of the finished run in ``run_dir``, checked against its manifest; None when the run is
    not finished (or not started).

    Raises:
        ManifestError: the run is finished but a file does not match its manifest.
    """
    manifest = read_manifest(run_dir) if Path(run_dir).is_dir() else None
    if manifest is None or not manifest["finished"]:
        return None
    check_finished_run(Path(run_dir))
    return json.loads((Path(run_dir) / SUMMARY_FILE).read_text())


def check_resumable(run_dir: Path) -> None:
    """Refuses ``--resume`` on a directory that holds no policy run to continue.

    Raises:
        FileNotFoundError: ``run_dir`` does not exist, or holds no run (no manifest).
    """
    if not run_dir.is_dir():
        raise FileNotFoundError(f"--resume {run_dir}: the directory does not exist; leave out --resume to start a run")
    if read_manifest(run_dir) is None:
        raise FileNotFoundError(
            f"--resume {run_dir}: it holds no policy run (no {MANIFEST_FILE}); leave out --resume to start one there"
        )
