"""What a mission asks of the synthesis stage: the objectives to optimise, trade-offs between them, and
the rule that selects one policy of the Pareto front (the thesis's Algorithm 7)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

# the quantity a front of a mission that can fail trades off: the probability of completing it (Pmax [F "done"]
# on a policy's chain); a trade-off or a selection names it ("the probability of completing")
COMPLETION = "completion"


@dataclass(frozen=True)
class Objective:
    """An expected reward structure to minimise or maximise ("battery", "risk", "goal", ...)."""

    name: str
    direction: str  # "min" | "max"

    def document(self) -> dict:
        return {"name": self.name, "direction": self.direction}


@dataclass(frozen=True)
class Constraint:
    """A bound a selected policy's expected value must keep: risk <= 0.2."""

    name: str
    op: str  # ">=", ">", "<=", "<"
    value: Fraction

    def document(self) -> dict:
        return {"name": self.name, "op": self.op, "value": float(self.value)}


@dataclass(frozen=True)
class TradeOff:
    """'Trade off battery against risk': the Pareto front of these objectives."""

    objectives: tuple[Objective, ...]

    def document(self) -> dict:
        return {"objectives": [o.document() for o in self.objectives]}


@dataclass(frozen=True)
class Selection:
    """'Select the policy with the most flags whose risk is at most 0.3 [that satisfies every requirement]'."""

    objective: Objective
    constraints: tuple[Constraint, ...] = ()
    satisfies_all: bool = False

    def document(self) -> dict:
        return {"objective": self.objective.document(), "constraints": [c.document() for c in self.constraints],
                "satisfies_all": self.satisfies_all}
