"""The compact layout (the default): no more state than the mission needs.

Counters only for locations the requirements count, sized to the largest count asked (saturating
where there is no cap); one flag variable per location holding flags; and interchangeable agents
(same type, never told apart by any requirement) merged into a sorted tuple, so the model does
not tell (r0 at a, r1 at b) from (r0 at b, r1 at a).
"""

from __future__ import annotations

import re

from amarlc.encode.layout import Counter, Layout
from amarlc.front.domain import Agent
from amarlc.front.mission import Mission, RequirementKind


def compact_counters(mission: Mission, needs: dict[str, int]) -> dict[str, Counter]:
    """A counter for each capped location (up to its cap) and each location a condition counts (up to the
    largest count asked, saturating): no more than the mission needs."""
    caps = mission.caps
    out = {}
    for loc in mission.domain.location_names:
        if loc in caps:
            out[loc] = Counter(f"visits_{loc}", caps[loc], True)
        elif needs.get(loc, 0) > 0:
            out[loc] = Counter(f"visits_{loc}", needs[loc], False)
    return out


class CompactLayout(Layout):
    encoding = "compact"
    module = "mission"

    def agent_classes(self) -> list[list[Agent]]:
        """Agents of one type, split wherever a goal, a requirement or a PCTL formula tells them apart."""
        d = self.domain
        classes = []
        for t in d.agent_types:
            members = [a for a in d.agents if a.type == t.name]
            if members:
                classes.append(members)
        for told_apart in self.mission.agent_sets + [(n,) for n in sorted(self._agents_named_in_pctl())]:
            s = set(told_apart)
            refined = []
            for cls in classes:
                inside = [a for a in cls if a.name in s]
                outside = [a for a in cls if a.name not in s]
                refined.extend(x for x in (inside, outside) if x)
            classes = refined
        return classes

    def _agents_named_in_pctl(self) -> set[str]:
        agents = {a.name for a in self.domain.agents}
        found = set()
        for r in self.mission.requirements:
            if r.kind == RequirementKind.PCTL:
                unquoted = re.sub(r'"[^"]*"', " ", r.formula)
                found |= agents & set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", unquoted))
        return found

    def make_counters(self, needs: dict[str, int]) -> dict[str, Counter]:
        return compact_counters(self.mission, needs)

    def flag_variable(self, location: str) -> str:
        return f"flag_{location}"

    def counter_comment(self, location: str, counter: Counter) -> str:
        bound = f"at most {counter.high}" if counter.capped else f"counted up to {counter.high}"
        return f"visits of {location}, {bound}"
