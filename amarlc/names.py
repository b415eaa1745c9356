"""Which user names may reach a generated model, and which identifiers amarlc keeps for itself."""

from __future__ import annotations

import re

IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

# Keywords of the PRISM language and of Storm's PRISM/property parsers: a user name used on its
# own as a model identifier (agent, cost, requirement ID) must not be one of these.
PRISM_KEYWORDS = frozenset(
    """A bool clock const ctmc C Cdiscount ctmdp double dtmc E endinit endinvariant endmodule
    endobservables endplayer endrewards endsystem F false filter formula func G global I init
    invariant int label LRA Lra max mdp min module multi nondeterministic observable observables
    of P Pmax Pmin pomdp popta probabilistic prob pta quantile R rate rewards Rmax Rmin S smg
    player stochastic system T Tmax Tmin true U W X M Mmin Mmax""".split()
)

# Identifiers that generated models use for their own purposes.
RESERVED = frozenset(
    """done stuck end finished init deadlock risk goal damage reward flags visits
    mission agent agents""".split()
)

# Prefixes of generated identifiers (visit counters, flags, agent status).
RESERVED_PREFIXES = ("visits", "visited_", "flag_", "goal", "status_", "amarlc_", "__")


def is_identifier(name: str) -> bool:
    return bool(IDENTIFIER.match(name))


def identifier_problem(name: str, standalone: bool) -> str | None:
    """Why name cannot be used in a generated model, or None when it can.

    standalone names become model identifiers on their own (agents, costs, requirement IDs);
    the others only appear inside generated compound names such as r0_p1_p2.
    """
    if not is_identifier(name):
        return "names must start with a letter or '_' and contain only letters, digits and '_'"
    if name.startswith("__"):
        return "names starting with '__' are reserved for amarlc"
    if standalone:
        if name in PRISM_KEYWORDS:
            return f"'{name}' is a keyword of the PRISM/Storm languages"
        if name in RESERVED:
            return f"'{name}' is used by amarlc in generated models"
        for prefix in RESERVED_PREFIXES:
            if name.startswith(prefix) and name != prefix.rstrip("_"):
                return f"names starting with '{prefix}' are used by amarlc in generated models"
    return None
