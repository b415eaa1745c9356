"""The one search for Pareto fronts: dichotomic weighted sums over a scalarisation.

Storm's multi-objective engine gives Pareto curves but no policy for them, so every front comes from
weighted-sum scalarisation: each weight vector becomes one single-objective problem, solved with its optimal
deterministic policy. The weights are found by dichotomic search (Aneja and Nair for two objectives, its
facet generalisation for three or more), so every vertex of the convex front is found without a grid; a
facet of three or more objectives whose normal leaves the positive orthant is no face of the front's lower
hull and gives no weight vector, and the vertices it hides are sought on a grid of weights instead, as are
those of a front whose extremes coincide (two objectives with one optimum: no first facet to divide).

Where the weighted problems are solved is the `Scalarisation`'s: Storm's whole model of a domain (reward
vectors, synthesis/front.py), the search engine on a domain's graph (front.py), a user's model with reward
vectors or with Storm's weight-vector checker (model_front.py). The builder works on its own mutable
candidates; what the fronts make of them is frozen.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Hashable, Mapping, Sequence

import numpy as np

TOLERANCE = 1e-6  # relative: a weighted value this much below a facet is a new vertex
EPSILON = 1e-4  # the other objectives' weight when one is optimised alone (the front's extremes)
MAX_DEPTH = 40  # halvings of one segment of a two-objective front
MAX_FACET_DEPTH = 12  # subdivisions of one facet of a front of three or more objectives
GRID = 6  # steps per objective of the weight grid probed when a facet is not a face of the front's lower hull


@dataclass
class Candidate:
    """A policy found by the search, before the front is known (ids are provisional until then)."""

    values: dict[Hashable, float]  # each objective's value, by the scalarisation's key
    weights: tuple[float, ...]
    policy: Any  # the scalarisation's: a scheduler of Storm's, a run found by search, ...


class Scalarisation(ABC):
    """Where one front's weighted problems are solved, and how precise their values are."""

    method: str  # for the report
    keys: Sequence[Hashable]  # the objectives, as the values of a policy are keyed (names, or positions)
    directions: Sequence[str]  # each objective's "min" or "max"
    precision: float = 1e-9  # relative: values this close are one point (and dominate within it)

    @abstractmethod
    def scales(self) -> list[float]:
        """Each objective's largest reward per move or choice (weights are normalised by them)."""

    @abstractmethod
    def weighted(self, coefficients: list[float]) -> tuple[Mapping[Hashable, float], Any] | None:
        """The policy minimising the sum of coefficient x objective (each coefficient signed by its objective's
        direction and divided by its scale), and its objectives' values; None when no policy qualifies."""


    def lexicographic(self, first: int, coefficients: list[float]) -> tuple[Mapping[Hashable, float], Any] | None:
        """The front's extreme of objective `first` exactly: its best value, then the least weighted sum of the others
        (`coefficients` as in `weighted`) among the policies that keep it; None when this scalarisation does not
        offer it (the weighted sum with the others at EPSILON is solved instead, the same policy unless the others
        trade more than EPSILON against it)."""
        return None


class FrontBuilder:
    """Dichotomic weighted-sum search over one scalarisation: the nondominated candidates."""

    def __init__(self, backend: Scalarisation):
        self.backend = backend
        self.keys = list(backend.keys)
        self.signs = [1.0 if d == "min" else -1.0 for d in backend.directions]
        self.scale = backend.scales()
        self.points: list[Candidate] = []
        self.solved: dict[tuple, Candidate | None] = {}
        self.hidden = False  # a facet whose normal leaves the positive orthant: vertices beneath it are not sought

    # --- one weighted problem ---------------------------------------------------------------
    def solve(self, weights, first: int | None = None) -> Candidate | None:
        """The weighted problem's candidate; with `first`, the extreme of that objective (weights EPSILON elsewhere)
        lexicographically when the scalarisation offers it (`Scalarisation.lexicographic`)."""
        key = tuple(round(float(w), 12) for w in weights)
        if key in self.solved:
            return self.solved[key]
        coefficients = [w * sign / s for w, s, sign in zip(weights, self.scale, self.signs)]
        found = self.backend.lexicographic(first, coefficients) if first is not None else None
        if found is None:
            found = self.backend.weighted(coefficients)
        if found is None:
            self.solved[key] = None
            return None
        values, policy = found
        precision = self.backend.precision
        for c in self.points:
            if all(abs(c.values[k] - values[k]) <= precision * max(1.0, abs(values[k])) for k in values):
                self.solved[key] = c
                return c
        candidate = Candidate(dict(values), tuple(float(w) for w in weights), policy)
        self.points.append(candidate)
        self.solved[key] = candidate
        return candidate

    def y(self, c: Candidate) -> np.ndarray:
        """A candidate in the normalised minimisation space."""
        return np.array([sign * c.values[k] / s for k, sign, s in zip(self.keys, self.signs, self.scale)])

    # --- dichotomic search ------------------------------------------------------------------
    def run(self) -> list[Candidate]:
        """The nondominated candidates, sorted (the order of the vertices' ids)."""
        k = len(self.keys)
        if k == 0:
            return []
        extremes = []
        for i in range(k):
            w = [EPSILON] * k
            w[i] = 1.0
            c = self.solve(w, first=i)
            if c is None:
                return []
            extremes.append(c)
        if k == 1:
            return [extremes[0]]
        if k == 2:
            self.segment(extremes[0], extremes[1], depth=0)
        else:
            self.facet(extremes[0], extremes[1], extremes[2], depth=0)
            if len({id(c) for c in extremes}) < k:  # two objectives share their optimum: the facet is degenerate
                self.hidden = True  # (a stochastic front: stopping at once is the least of every cost)
            if self.hidden:
                self.grid(k)
        return self.nondominated()

    def segment(self, a: Candidate, b: Candidate, depth: int) -> None:
        ya, yb = self.y(a), self.y(b)
        if a is b or np.allclose(ya, yb) or depth > MAX_DEPTH:
            return
        normal = np.array([ya[1] - yb[1], yb[0] - ya[0]])
        if normal[0] <= 0 or normal[1] <= 0:
            return
        normal = normal / normal.sum()
        c = self.solve(normal)
        if c is None or c is a or c is b:
            return
        if normal @ self.y(c) < normal @ ya - TOLERANCE * max(1.0, abs(normal @ ya)):
            self.segment(a, c, depth + 1)
            self.segment(c, b, depth + 1)

    def facet(self, a: Candidate, b: Candidate, c: Candidate, depth: int) -> None:
        ya, yb, yc = self.y(a), self.y(b), self.y(c)
        normal = np.cross(yb - ya, yc - ya)
        if normal.sum() < 0:
            normal = -normal
        if depth > MAX_FACET_DEPTH or np.linalg.norm(normal) < 1e-12:
            return
        if (normal < -1e-12).any():  # no weight vector: the vertices beneath are left to the grid
            self.hidden = True
            return
        normal = np.clip(normal, 0, None)
        normal = normal / normal.sum()
        d = self.solve(normal)
        if d is None or any(d is x for x in (a, b, c)):
            return
        if normal @ self.y(d) < normal @ ya - TOLERANCE * max(1.0, abs(normal @ ya)):
            self.facet(d, b, c, depth + 1)
            self.facet(a, d, c, depth + 1)
            self.facet(a, b, d, depth + 1)

    def grid(self, k: int) -> None:
        """Every weight vector of a grid over the simplex (GRID steps per objective, none below EPSILON): the
        vertices a facet that is not a face of the lower hull hides."""
        for combo in _simplex(k, GRID):
            self.solve([max(c / GRID, EPSILON) for c in combo])

    def dominates(self, q: Candidate, p: Candidate) -> bool:
        """q at least as good as p in every objective and better in one, beyond the scalarisation's precision."""
        e = [self.backend.precision * max(1.0, abs(p.values[k])) for k in self.keys]
        qs = [s * q.values[k] for s, k in zip(self.signs, self.keys)]
        ps = [s * p.values[k] for s, k in zip(self.signs, self.keys)]
        return all(x <= y + d for x, y, d in zip(qs, ps, e)) and any(x < y - d for x, y, d in zip(qs, ps, e))

    def nondominated(self) -> list[Candidate]:
        keep = [p for p in self.points if not any(q is not p and self.dominates(q, p) for q in self.points)]
        keep.sort(key=lambda c: tuple(self.y(c)))
        return keep


def _simplex(k: int, n: int):
    """Every composition of n into k non-negative parts."""
    if k == 1:
        yield (n,)
        return
    for first in range(n + 1):
        for rest in _simplex(k - 1, n - first):
            yield (first, *rest)


__all__ = ["Candidate", "FrontBuilder", "Scalarisation", "TOLERANCE"]
