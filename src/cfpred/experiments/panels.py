"""The paper's Fig. 4 panels as grids of arms: which runs each panel holds and which claims it tests.

An arm is a name, a label for the plot and the :class:`~cfpred.rl.config.PolicyTrainConfig` fields it sets
on top of the profile's online run. A claim compares two arms on the mean success rate over the run (the
area under the curve of the last-100 success rate, divided by the budget, so that learning sooner counts;
over the shorter budget when one arm's is cut):
``beats`` agrees when the whole 95 % interval of the difference is above zero, ``matches`` when it lies
above -:data:`MATCH_MARGIN` (the method is at most that much worse), and neither gives a verdict where no arm
of the claim learns (:data:`LEARNING_FLOOR`). The paper's text (Sec. V) states:

- A: counterfactual predictions outperform the other representations, all under the oracle reward;
- B: the auxiliary reward is as good as ("competent with") the oracle reward and outperforms VICE and the
  terminal reward, on [psi, F];
- C: the same on [success-classifier features, F];
- D: force feedback improves learning, under the oracle and under the auxiliary reward.

The paper trains with SAC; cfpred's panels with the paper profile's CrossQ, and ``B_sac`` repeats panel B with
SAC. Within a panel the arms share learner, batch and budget, or the difference is an arm of its own: panel A's
end-to-end CNN runs SAC at a cut budget and batch (:data:`END_TO_END_STEPS`), so psi runs on that learner and
budget too (``psi_end_to_end_learner``), and the claim between those two is the like-for-like one.

Arms whose state or reward is not in the registries yet (:data:`cfpred.rl.states.STATES`,
:data:`cfpred.rl.rewards.REWARDS`) are listed by :func:`missing_providers`; a panel runs only the arms that
exist, chosen with ``--arms``, and its verdicts say which claims lack an arm.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

from cfpred.experiments.pipeline import PROFILES
from cfpred.rl.rewards import REWARDS
from cfpred.rl.states import END_TO_END_SIDE, STATES

PANEL_STEPS = PROFILES["paper"].policy["steps"]
"""Online steps per run by default: the paper profile's budget."""
MATCH_MARGIN = 0.1
"""How much lower the method's mean success rate may be than the oracle's for "matches" to agree."""
LEARNING_FLOOR = 0.5
"""The final success rate (last 100 episodes, mean over seeds) one arm of a claim must reach for a verdict:
between two arms that both stay below it, a difference says which fails less, not which learns better."""
MIN_VERDICT_SEEDS = 2
"""Seeds each arm of a claim needs for a verdict: a bootstrap over one seed cannot see the seeds' spread."""
END_TO_END_STEPS = 50_000
"""The end-to-end arm's cut budget: its training loop runs at 10 to 13 env steps/s on one core (7 to 15 ms a
step for psi's), so half the panel's budget, about 80 min a run; the other arms reach 80 % by about 22k."""
END_TO_END_BATCH = 128
"""The end-to-end arm's batch: a gradient step on 256 images costs 2.6 times one on 128 (94.8 ms against 36.3)."""
END_TO_END_ALGO = "sac"
"""The end-to-end arm's learner: SAC with DrQ's image shifts (``cfpred.rl.pixels``), the field's recipe for
pixels; CrossQ without shifts, the other arms' learner, did not stay stable on pixels (docs/fig4.md)."""
END_TO_END_LEARNER = {"batch_size": END_TO_END_BATCH, "algo": END_TO_END_ALGO}
"""The end-to-end arm's learner settings, which panel A's like-for-like psi arm shares."""


@dataclasses.dataclass(frozen=True)
class Arm:
    """One line of a panel.

    Attributes:
        name: The arm's directory name and ``--arms`` key.
        label: Its legend entry.
        overrides: ``PolicyTrainConfig`` fields it sets on the profile's run.
        steps: A cut budget: its runs stop there (or at the panel's budget if that is smaller). None: the
            panel's budget.
    """

    name: str
    label: str
    overrides: dict[str, Any]
    steps: int | None = None

    def budget(self, panel_steps: int) -> int:
        """The online steps of this arm's runs in a panel of ``panel_steps``."""
        return panel_steps if self.steps is None else min(self.steps, panel_steps)


@dataclasses.dataclass(frozen=True)
class Claim:
    """The paper's statement that ``method`` ``relation`` ``baseline``."""

    method: str
    relation: Literal["beats", "matches"]
    baseline: str


@dataclasses.dataclass(frozen=True)
class Panel:
    """A Fig. 4 panel: its title, arms and claims."""

    title: str
    arms: tuple[Arm, ...]
    claims: tuple[Claim, ...]

    def arm(self, name: str) -> Arm:
        """The arm called ``name``.

        Raises:
            ValueError: the panel has no such arm.
        """
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise ValueError(f"the panel has no arm {name!r}; its arms: {', '.join(a.name for a in self.arms)}")


def _rewards_on(state: str, **learner: Any) -> tuple[Arm, ...]:
    """The reward arms of panels B and C on ``state``, with the ``learner`` fields (e.g. ``algo``) on each."""
    rewards = (
        ("auxiliary", "auxiliary (alpha - 1, cfpred's)", {"reward": "auxiliary"}),
        ("auxiliary_literal", "auxiliary, literal (alpha, the paper's)", {"reward": "auxiliary", "alpha_offset": 0.0}),
        ("oracle", "oracle (staged, true poses)", {"reward": "oracle"}),
        ("vice", "VICE", {"reward": "vice"}),
        ("terminal", "terminal (+-10)", {"reward": "terminal"}),
    )
    return tuple(Arm(name, label, {"state": state, **reward, **learner}) for name, label, reward in rewards)


REWARD_CLAIMS = (
    Claim("auxiliary", "matches", "oracle"),
    Claim("auxiliary", "beats", "vice"),
    Claim("auxiliary", "beats", "terminal"),
)
"""The claims of panels B and C."""


PANELS: dict[str, Panel] = {
    "A": Panel(
        "State representations under the oracle reward",
        (
            Arm("psi", "counterfactual predictions psi", {"state": "psi", "reward": "oracle"}),
            Arm(
                "classifier",
                "success-classifier features",
                {"state": "classifier_features", "reward": "oracle"},
            ),
            Arm("pose_regression", "pose-regression features", {"state": "pose_features", "reward": "oracle"}),
            Arm(
                "end_to_end",
                f"end-to-end CNN ({END_TO_END_SIDE} x {END_TO_END_SIDE}, {END_TO_END_STEPS // 1000}k steps)",
                {"state": "end_to_end", "reward": "oracle", **END_TO_END_LEARNER},
                steps=END_TO_END_STEPS,
            ),
            Arm("true_pose", "true pose (upper bound, not in the paper)", {"state": "true_pose", "reward": "oracle"}),
            Arm(
                "psi_end_to_end_learner",
                f"psi on the end-to-end arm's learner ({END_TO_END_ALGO.upper()}, batch {END_TO_END_BATCH}, "
                f"{END_TO_END_STEPS // 1000}k steps)",
                {"state": "psi", "reward": "oracle", **END_TO_END_LEARNER},
                steps=END_TO_END_STEPS,
            ),
        ),
        (
            *(Claim("psi", "beats", baseline) for baseline in ("classifier", "pose_regression", "end_to_end")),
            Claim("psi_end_to_end_learner", "beats", "end_to_end"),
        ),
    ),
    "B": Panel("Rewards on [psi, F]", _rewards_on("psi"), REWARD_CLAIMS),
    "B_sac": Panel(
        "Rewards on [psi, F], with SAC (the paper's learner)", _rewards_on("psi", algo="sac"), REWARD_CLAIMS
    ),
    "C": Panel("Rewards on [success-classifier features, F]", _rewards_on("classifier_features"), REWARD_CLAIMS),
    "D": Panel(
        "With and without force",
        (
            Arm("oracle_force", "oracle, [psi, F]", {"reward": "oracle"}),
            Arm("oracle_no_force", "oracle, psi only", {"reward": "oracle", "include_force": False}),
            Arm("auxiliary_force", "auxiliary, [psi, F]", {"reward": "auxiliary"}),
            Arm("auxiliary_no_force", "auxiliary, psi only", {"reward": "auxiliary", "include_force": False}),
        ),
        (Claim("oracle_force", "beats", "oracle_no_force"), Claim("auxiliary_force", "beats", "auxiliary_no_force")),
    ),
}
"""The four panels by their letter in ``--panel``, and panel B again with the paper's learner, SAC (``B_sac``:
the profile's CrossQ learner replaced by SBX's SAC with its target networks, every other setting the same),
so that B's verdicts are seen not to hinge on CrossQ."""
PANEL_LETTERS = tuple(PANELS)


def missing_providers(arm: Arm) -> list[str]:
    """The state and reward names ``arm`` asks for that the registries do not hold (yet)."""
    missing = []
    if arm.overrides.get("state", "psi") not in STATES:
        missing.append(f"state {arm.overrides['state']!r}")
    if arm.overrides.get("reward", "auxiliary") not in REWARDS:
        missing.append(f"reward {arm.overrides['reward']!r}")
    return missing


def panel_named(letter: str) -> Panel:
    """The panel ``letter``.

    Raises:
        ValueError: an unknown letter.
    """
    if letter not in PANELS:
        raise ValueError(f"unknown panel {letter!r}; choose one of {', '.join(PANELS)}")
    return PANELS[letter]


def chosen_arms(panel: Panel, names: tuple[str, ...] | None) -> tuple[Arm, ...]:
    """The arms to run: ``names`` (all of the panel's when None), each of which must exist and be runnable.

    Raises:
        ValueError: an unknown arm, or one whose state or reward is not implemented (the message lists the
            runnable arms).
    """
    arms = panel.arms if names is None else tuple(panel.arm(name) for name in names)
    blocked = {arm.name: missing_providers(arm) for arm in arms if missing_providers(arm)}
    if blocked:
        runnable = [arm.name for arm in panel.arms if not missing_providers(arm)]
        listed = "; ".join(f"{name} needs {', '.join(needs)}" for name, needs in blocked.items())
        raise ValueError(f"{listed}, which cfpred does not have yet; run the others with --arms {','.join(runnable)}")
    return arms
