"""Search-based answers: for deterministic domains the mission's product graph explored on the fly (never built
whole), with every run it reports re-checked by Storm; for missions with damage, heuristic search for MDPs with
lower and upper bounds (stochastic.py) on the generated model explored state by state (explicit.py), heuristics
from the deterministic relaxation (damage.py), each policy it reports re-checked by Storm.

problem.py turns a mission into the canonical graph as arrays (and says why the engine does not
apply when it does not), kernel.py holds the compiled A* and breadth-first loops, engine.py answers
requirements and returns the runs that witness or attain the answers, formula.py reads Storm's
property text for the goals, estimate.py bounds and counts the states of the full model before
Storm builds it.
"""
