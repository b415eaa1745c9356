"""Scale: map A against Storm's sparse engine on the thesis's Appendix A model, and the patrol family.

    python bench/scale.py                       # everything (the baseline alone takes minutes and ~10 GB)
    python bench/scale.py --no-baseline         # map A without the Storm baseline
    python bench/scale.py --family-only --points 6 12 --robots 1 2 3 4 5 6 --timeout 60

Map A: the baseline is Storm's sparse engine (stormpy, nothing of amarlc's in the loop but the PRISM text)
on the thesis layout of map A, which is Listing A.1 (13,277,741 states), answering the thesis's two
questions, least expected battery and least expected risk until done. Against it: `amarlc check
examples/map-a/mission.req` and `amarlc compile` (front, policies, masks, pictures) end to end, each in
its own process: seconds, peak memory (the process's maximum resident set), values, which engine answered.

Map A with damage (`, damage 0.02` after every `risk 0.1`): the baseline is Storm's sparse engine on amarlc's own
(compact) encoding, measured once and cached in bench/scale-damage-baseline.json (`--damage-baseline` measures it
again: ~12 GB, 15-40 minutes); against it `amarlc check` on the whole mission (each value the found policy's as
Storm re-checks it, with the proven interval, and which equal the baseline's) and `amarlc compile` (the stochastic
front by the search engine, its policies and masks), each in its own process.
The stochastic patrol table: the family below with the same damage on its risky routes, 8 and 12 points, 1 to 6
robots, the stochastic engine on Q1 (greatest probability of completing) and R1 (at least 0.8).

    python bench/scale.py --damage-only --timeout 60
    python bench/scale.py --stochastic-patrol-only --damage-points 8 12 --robots 1 2 3 4 5 6   # the patrol alone

Last, the shipped infiltration and search-rescue with damage on their risky doors against themselves as shipped
(bench/damage_examples.py; the goal: within 3 times the time).

The patrol family: a ring of N points with chords, k robots of one type spread over it, two points in a
risky zone; every point visited at least 3 times, none more than 4, no robot left in the zone at the end;
least expected battery (R1) and risk (R2). Each configuration runs `amarlc check --json` with each
encoding (thesis, compact) and each engine (Storm's sparse engine on the whole model, the search engine),
with a time limit per run (`--timeout`, the issue's 60 s). Storm's engine, once it fails (time limit,
refused by the limits) at k robots, is not tried with more robots on the same ring (its model only
grows); the search engine is tried on every team (its time depends on the flow's branching). The
table ends with the largest team each method verified within the limit, and whether every method
that answered gave the same values.
Ratios are against the baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MAP_A = ROOT / "examples" / "map-a" / "mission.req"

# Storm's sparse engine on a mission's model in an encoding of amarlc's: argv mission, model file, formulas
# (JSON), encoding; prints states, transitions, build and check seconds and the values in the initial state.
BASELINE = textwrap.dedent("""
    import json, sys, time
    import stormpy
    from amarlc import pipeline
    from amarlc.options import CompileOptions
    text = pipeline.prepare(sys.argv[1], CompileOptions(encoding=sys.argv[4])).prism_text
    start = time.perf_counter()
    with open(sys.argv[2], "w") as f:
        f.write(text)
    program = stormpy.parse_prism_program(sys.argv[2])
    formulas = json.loads(sys.argv[3])
    props = stormpy.parse_properties(";".join(formulas), program)
    model = stormpy.build_model(program, props)
    built = time.perf_counter() - start
    results = [stormpy.model_checking(model, p, only_initial_states=True)[model.initial_states[0]] for p in props]
    values = [float(r.value) if hasattr(r, "value") else float(r) for r in results]
    print(json.dumps({"states": model.nr_states, "transitions": model.nr_transitions, "build": built,
                      "check": time.perf_counter() - start - built, "values": values}))
""")
MAP_A_QUESTIONS = ('R{"battery"}min=? [F "done"]', 'R{"risk"}min=? [F "done"]')


DAMAGE_CACHE = ROOT / "bench" / "scale-damage-baseline.json"
DAMAGE_QUESTIONS = ('Pmax=? [F "done"]', 'R{"battery"}min=? [F "end"]', 'R{"risk"}min=? [F "end"]')

# Storm's sparse engine (BASELINE) on amarlc's own (compact) encoding of map A with damage: the values every other
# method must match. It needs about 12 GB and 15 minutes, so it runs once and is cached (DAMAGE_CACHE).


def measure(cmd: list[str], timeout: float, cwd: Path | None = None, limit_kb: int | None = None) -> dict:
    """Run cmd in its own process: exit code, wall seconds, CPU seconds, peak memory (MB), stdout, stderr; a run over the
    time limit is killed (with its process group) and reported as such."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, cwd=cwd, start_new_session=True,
                                preexec_fn=_limited(limit_kb) if limit_kb else None)
        timed_out = False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() - start > timeout:
                os.killpg(proc.pid, signal.SIGKILL)
                pid, status, usage = os.wait4(proc.pid, 0)
                timed_out = True
                break
            time.sleep(0.02)
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return {"rc": proc.returncode, "seconds": wall, "cpu": usage.ru_utime + usage.ru_stime,
                "peak_mb": usage.ru_maxrss / 1024, "timed_out": timed_out,
                "stdout": out.read().decode(), "stderr": err.read().decode()}


def amarlc(*args: str) -> list[str]:
    return [sys.executable, "-m", "amarlc", *args]


def _values(doc: dict) -> dict[str, float]:
    return {r["id"]: r["value"] for r in doc["requirements"] if r["id"] in ("R1", "R2")}


def _engines(doc: dict) -> str:
    """Which engine answered which requirement, in short."""
    by: dict[str, list[str]] = {}
    for r in doc["requirements"]:
        if r.get("engine"):
            how = r["engine"]
            if r.get("method"):
                how += " (" + r["method"].split("(")[-1].rstrip(")").replace(", optimal", "") + ")" \
                    if "(" in r["method"] else ""
            by.setdefault(how, []).append(r["id"])
    return "; ".join(f"{how}: {', '.join(ids)}" for how, ids in by.items())


def _failure(m: dict) -> str:
    if m["timed_out"]:
        return "time limit"
    lines = [line for line in m["stderr"].splitlines() if "error" in line]
    if m["rc"] == 2 and "E0702" in m["stderr"]:
        return "refused: too large"
    return f"exit {m['rc']}: {(lines or m['stderr'].splitlines() or [''])[-1][:90]}"


# --- map A -----------------------------------------------------------------------------------------


def map_a(baseline: bool, timeout: float) -> None:
    print("## Map A (thesis section 4.3.1, Appendix A)\n")
    print(f"{'run':<44} {'seconds':>8} {'peak MB':>8} {'battery':>8} {'risk':>6}  notes")
    base = None
    if baseline:
        with tempfile.TemporaryDirectory() as tmp:
            m = measure([sys.executable, "-c", BASELINE, str(MAP_A), str(Path(tmp) / "listing-a1.prism"),
                         json.dumps(MAP_A_QUESTIONS), "thesis"], timeout)
        if m["rc"] == 0:
            doc = json.loads(m["stdout"].strip().splitlines()[-1])
            base = m["seconds"]
            print(f"{'baseline: Storm sparse, thesis model (A.1)':<44} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f} "
                  f"{doc['values'][0]:>8.6g} {doc['values'][1]:>6.6g}  {doc['states']:,} states, "
                  f"{doc['transitions']:,} transitions; build {doc['build']:.0f} s, checks {doc['check']:.0f} s",
                  flush=True)
        else:
            print(f"{'baseline: Storm sparse, thesis model (A.1)':<44} {_failure(m)}", flush=True)
    m = measure(amarlc("check", str(MAP_A), "--json"), timeout)
    if m["rc"] in (0, 1):
        doc = json.loads(m["stdout"])
        v = _values(doc)
        ratio = f"; {base / m['seconds']:.0f}x faster than the baseline" if base else ""
        print(f"{'amarlc check':<44} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f} {v['R1']:>8.6g} {v['R2']:>6.6g}  "
              f"{_engines(doc)}{ratio}", flush=True)
    else:
        print(f"{'amarlc check':<44} {_failure(m)}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        m = measure(amarlc("compile", str(MAP_A), "-o", str(out)), timeout)
        if m["rc"] in (0, 1):
            doc = json.loads((out / "results.json").read_text())
            v = _values(doc)
            pareto = json.loads((out / "pareto.json").read_text()) if (out / "pareto.json").exists() else {}
            goal = "within" if m["seconds"] <= 30 and m["peak_mb"] <= 2048 else "outside"
            ratio = f"; {base / m['seconds']:.0f}x faster than the baseline" if base else ""
            print(f"{'amarlc compile (front, policies, masks, pictures)':<44} {m['seconds']:>8.1f} "
                  f"{m['peak_mb']:>8.0f} {v['R1']:>8.6g} {v['R2']:>6.6g}  {len(pareto.get('vertices', []))} "
                  f"vertex(es) by {pareto.get('method', '?')}; {goal} 30 s and 2 GB{ratio}", flush=True)
        else:
            print(f"{'amarlc compile':<44} {_failure(m)}", flush=True)
    print()


# --- map A with damage ------------------------------------------------------------------------------


def map_a_damage_domain(folder: Path) -> Path:
    """map-a-damage.domain in `folder`: map A with `, damage 0.02` after every `risk 0.1` (the thesis: risk is
    the probability of damage)."""
    text = (MAP_A.parent / "map-a.domain").read_text()
    lines = [line + ", damage 0.02" if line.rstrip().endswith("risk 0.1") else line for line in text.splitlines()]
    domain = folder / "map-a-damage.domain"
    domain.write_text("\n".join(lines) + "\n")
    return domain


def map_a_damage(folder: Path) -> Path:
    """Map A with damage (map_a_damage_domain) and the questions a user asks of a mission that can fail."""
    map_a_damage_domain(folder)
    mission = folder / "mission.req"
    mission.write_text('mission "Radiation patrol, map A, with damage" uses "map-a-damage.domain"\n'
                       "G1: Every patrol point shall be visited at least 3 times.\n"
                       "G2: No patrol point shall be visited more than 4 times.\n"
                       "G3: When the mission is complete, no robot shall be in an irradiated zone.\n"
                       "Q1: What is the maximum probability that eventually the mission is complete?\n"
                       "R1: The mission shall be complete with probability at least 0.95.\n"
                       "R2: Minimise the expected battery until the mission is over.\n"
                       "R3: Minimise the expected risk until the mission is over.\n"
                       "T1: Trade off the probability of completing against battery.\n"
                       "S1: Select the policy with the least battery whose probability of completing is at least "
                       "0.95.\n")
    return mission


def _limited(kb: int):
    def limit() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (kb * 1024, kb * 1024))
    return limit


def damage_baseline(timeout: float, rerun: bool) -> dict | None:
    """Storm's sparse engine on amarlc's encoding of map A with damage, from the cache unless `rerun` (then
    measured once, within 14 GB of address space, and cached)."""
    if DAMAGE_CACHE.exists() and not rerun:
        return json.loads(DAMAGE_CACHE.read_text())
    if not rerun:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        mission = map_a_damage(Path(tmp))
        m = measure([sys.executable, "-c", BASELINE, str(mission), str(Path(tmp) / "model.prism"),
                     json.dumps(DAMAGE_QUESTIONS), "compact"], timeout, limit_kb=14_000_000)
    doc = {"rc": m["rc"], "seconds": m["seconds"], "peak_mb": m["peak_mb"], "timed_out": m["timed_out"],
           "load_average": os.getloadavg()[0], "questions": list(DAMAGE_QUESTIONS)}
    if m["rc"] == 0:
        doc.update(json.loads(m["stdout"].strip().splitlines()[-1]))
    else:
        doc["failure"] = _failure(m)
        doc["stderr"] = m["stderr"][-2000:]
    DAMAGE_CACHE.write_text(json.dumps(doc, indent=1) + "\n")
    return doc


# the stochastic engine alone on chosen requirements of a mission, in its own process: per requirement the value
# (the found policy's), the proven interval, Storm's re-check, states expanded, seconds
ENGINE_ALONE = textwrap.dedent("""
    import json, sys, time
    from amarlc import pipeline
    from amarlc.options import CompileOptions
    from amarlc.search import engine
    from amarlc.search.recheck import recheck_all
    wanted = sys.argv[2].split(",")
    prepared = pipeline.prepare(sys.argv[1], CompileOptions(engine="search"))
    search = prepared.source.search_input()[0]
    reqs = [r for r in prepared.mission.requirements if r.id in wanted]
    start = time.perf_counter()
    report = engine.answer(search.problem, reqs, 10**8)
    searched = time.perf_counter() - start
    chains = recheck_all(search.model_text, search.encoded.ir, report.runs, reqs)
    out = {"search_seconds": searched, "recheck_seconds": time.perf_counter() - start - searched, "rows": {}}
    for r in reqs:
        a = report.answers.get(r.id)
        if a is None:
            out["rows"][r.id] = {"unanswered": report.unanswered.get(r.id, "")}
            continue
        chain = chains[a.run] if a.run is not None else None
        out["rows"][r.id] = {"value": a.value, "lower": a.lower, "upper": a.upper, "explored": a.explored,
                             "seconds": a.seconds, "storm": chain.values[r.id] if chain else None,
                             "chain_states": chain.states if chain else None}
    print(json.dumps(out))
""")


def _engine_alone(mission: Path, ids: str, timeout: float) -> tuple[dict, dict | None]:
    m = measure([sys.executable, "-c", ENGINE_ALONE, str(mission), ids], timeout)
    doc = json.loads(m["stdout"].strip().splitlines()[-1]) if m["rc"] == 0 else None
    return m, doc


def _row_text(row: dict) -> str:
    if "unanswered" in row:
        return f"left to Storm: {row['unanswered'][:70]}"
    v = row["value"]
    text = f"{v}" if isinstance(v, bool) else f"{v:.6g}"
    if row.get("lower") is not None:
        text += f" in [{row['lower']:.6g}, {row['upper']:.6g}]"
    if row.get("storm") is not None:
        s = row["storm"]
        text += f", Storm on the policy's chain ({row['chain_states']:,} states): " + (
            f"{s}" if isinstance(s, bool) else f"{s:.6g}")
    return text


def map_a_with_damage(timeout: float) -> None:
    print("## Map A with damage (`, damage 0.02` after every `risk 0.1`)\n")
    base = damage_baseline(timeout, rerun=False)
    print(f"{'run':<48} {'seconds':>8} {'peak MB':>8}  values")
    if base and base.get("rc") == 0:
        v = base["values"]
        print(f"{'baseline: Storm sparse, amarlc encoding (cached)':<48} {base['seconds']:>8.0f} {base['peak_mb']:>8.0f}  "
              f"Pmax done {v[0]:.6g}, battery until over {v[1]:.6g}, risk until over {v[2]:.6g}; "
              f"{base['states']:,} states, build {base['build']:.0f} s, checks {base['check']:.0f} s "
              f"(load {base['load_average']:.1f}; bench/{DAMAGE_CACHE.name})", flush=True)
        reference = base["seconds"]
    else:
        print(f"{'baseline: not measured here; the issue figure':<48} {740:>8} {11900:>8}  (740 s CPU, 11.9 GB)")
        reference = 740.0
    storm_values = dict(zip(("Q1", "R2", "R3"), base["values"])) if base and base.get("rc") == 0 else {}
    with tempfile.TemporaryDirectory() as tmp:
        mission = map_a_damage(Path(tmp))
        m = measure(amarlc("check", str(mission), "--json"), timeout)
        if m["rc"] in (0, 1):
            doc = json.loads(m["stdout"])
            rows = {r["id"]: r for r in doc["requirements"]}
            vals = ", ".join(f"{r['id']} {r['value']:.6g}" if isinstance(r["value"], float) else f"{r['id']} {r['value']}"
                             for r in doc["requirements"] if r.get("value") is not None)
            same = [rid for rid, v in storm_values.items() if rid in rows and isinstance(rows[rid].get("value"), float)
                    and abs(rows[rid]["value"] - v) <= 1e-6 * max(1.0, abs(v))]
            intervals = "; ".join(f"{rid} optimum in [{rows[rid]['bounds'][0]:.6g}, {rows[rid]['bounds'][1]:.6g}]"
                                  for rid in ("Q1", "R2", "R3") if rid in rows and rows[rid].get("bounds"))
            print(f"{'amarlc check (every requirement)':<48} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  {vals}; "
                  f"equal to the baseline's: {', '.join(same) or 'none'} of {', '.join(storm_values)}; {intervals}; "
                  f"{_engines(doc)}; {reference / m['seconds']:.0f}x faster than the baseline", flush=True)
        else:
            print(f"{'amarlc check (every requirement)':<48} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  {_failure(m)}",
                  flush=True)
        out = Path(tmp) / "out"
        m = measure(amarlc("compile", str(mission), "-o", str(out)), timeout)
        pareto = out / "pareto.json"
        if m["rc"] in (0, 1) and pareto.exists():
            doc = json.loads(pareto.read_text())
            points = "; ".join(f"{v['id']}{'*' if v['id'] == doc.get('selected') else ''} " + ", ".join(
                f"{k} {x:.6g}" for k, x in v["values"].items()) for v in doc["vertices"])
            masks = "masks written" if (out / "masks" / "masks.json").exists() else "no masks"
            print(f"{'amarlc compile (front, policies, masks)':<48} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  "
                  f"front {points} (* selected: {doc.get('selected') or 'none, do not deploy'}); {masks}; "
                  f"{doc['method']}; {reference / m['seconds']:.0f}x faster than the baseline", flush=True)
        else:
            print(f"{'amarlc compile (front, policies, masks)':<48} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  "
                  f"{_failure(m)}", flush=True)
    print()


def stochastic_patrol(points: list[int], robots: list[int], timeout: float, storm: bool = True) -> None:
    """The stochastic engine alone on Q1, R1 and R2 of each ring and team; with `storm`, also Storm's sparse engine on
    the whole (plain) model for Q1, from the smallest team up until it fails on a ring (its model only grows), within
    3 GB: the engine's value must be Storm's."""
    print(f"## Stochastic patrol (the family above, `damage 0.02` on the risky routes; limit {timeout:.0f} s)\n")
    print(f"{'points':>6} {'robots':>6} {'expanded':>9} {'seconds':>8} {'peak MB':>8}  Q1 (Pmax complete), R1 (>= 0.8), "
          "R2 (least battery until over); engine")
    agree = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in points:
            storm_failed = not storm
            for k in robots:
                mission = damage_family(n, k, Path(tmp))
                m, doc = _engine_alone(mission, "Q1,R1,R2", timeout)
                q1 = None
                if doc is None:
                    print(f"{n:>6} {k:>6} {'':>9} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  {_failure(m)}", flush=True)
                else:
                    explored = max((row.get("explored", 0) for row in doc["rows"].values()), default=0)
                    rows = "; ".join(f"{rid}: {_row_text(row)}" for rid, row in doc["rows"].items())
                    q1 = doc["rows"].get("Q1", {}).get("value")
                    print(f"{n:>6} {k:>6} {explored:>9,} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  {rows}; search "
                          f"(stochastic), Storm re-checks", flush=True)
                if storm_failed:
                    continue
                m = measure([sys.executable, "-c", BASELINE, str(mission), str(Path(tmp) / "plain.prism"),
                             json.dumps(['Pmax=? [F "done"]']), "compact"], timeout, limit_kb=3_000_000)
                if m["rc"] != 0:
                    storm_failed = True
                    print(f"{n:>6} {k:>6} {'Storm':>9} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  Storm's sparse engine on "
                          f"the whole model: {_failure(m)} (not tried with more robots)", flush=True)
                    continue
                base = json.loads(m["stdout"].strip().splitlines()[-1])
                same = q1 is not None and abs(q1 - base["values"][0]) <= 1e-6
                if q1 is not None:
                    agree.append(same)
                print(f"{n:>6} {k:>6} {'Storm':>9} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f}  Storm's sparse engine on the "
                      f"whole model: Q1 {base['values'][0]:.6g} ({base['states']:,} states)"
                      + ("" if q1 is None else f"; the engine's value {'equal' if same else 'DIFFERS'}"), flush=True)
    print("\nR2 (battery until the mission is over) is the found policy's value, Storm's on its chain, with the proven "
          "interval (exact where it closes).")
    if agree:
        print(f"Storm and the stochastic engine agree on Q1 wherever both answered ({len(agree)} teams): {all(agree)}")


# --- the patrol family ----------------------------------------------------------------------------


def family(n: int, k: int, folder: Path) -> Path:
    """A ring of n points with chords, k robots spread over it, two risky points (the zone)."""
    pts = [f"p{i}" for i in range(n)]
    routes = [(pts[i], pts[(i + 1) % n], 2 + (i % 3 == 0)) for i in range(n)]
    routes += [(pts[i], pts[(i + n // 2) % n], 3) for i in range(0, n // 2, 3)]
    hot = {pts[n // 2 - 1], pts[n // 2]}
    lines = [f'domain "patrol ring of {n}"', "locations " + " ".join(pts), "kind patrol point: " + " ".join(pts),
             "zone hot: " + " ".join(sorted(hot)), "cost battery", "agent type robot"]
    lines += [f"agent r{i}: robot at p{(i * n) // k % n}" for i in range(k)]
    lines += [f"route {a} <-> {b}: battery {c}" + (", risk 0.05" if a in hot or b in hot else "")
              for a, b, c in routes]
    (folder / f"ring{n}x{k}.domain").write_text("\n".join(lines) + "\n")
    mission = folder / f"ring{n}x{k}.req"
    mission.write_text(f'mission "patrol ring, {k} robots on {n} points" uses "ring{n}x{k}.domain"\n'
                       "G1: Every patrol point shall be visited at least 3 times.\n"
                       "G2: No patrol point shall be visited more than 4 times.\n"
                       "G3: When the mission is complete, no robot shall be in a hot zone.\n"
                       "R1: Minimise the expected battery until the mission is complete.\n"
                       "R2: Minimise the expected risk until the mission is complete.\n")
    return mission


METHODS = [("thesis", "sparse"), ("compact", "sparse"), ("thesis", "search"), ("compact", "search")]


def damage_family(n: int, k: int, folder: Path) -> Path:
    """The patrol family with `damage 0.02` on its risky routes and the issue's requirements of a mission that can
    fail (Q1: the greatest probability of completing; R1: at least 0.8; R2: the least battery until over)."""
    mission = family(n, k, folder)
    domain = folder / f"ring{n}x{k}.domain"
    domain.write_text(domain.read_text().replace("risk 0.05", "risk 0.05, damage 0.02"))
    mission.write_text(mission.read_text().split("R1:")[0]
                       + "Q1: What is the maximum probability that eventually the mission is complete?\n"
                       + "R1: The mission shall be complete with probability at least 0.8.\n"
                       + "R2: Minimise the expected battery until the mission is over.\n")
    return mission


def patrol(points: list[int], robots: list[int], timeout: float) -> None:
    print(f"## Patrol family (ring with chords; >= 3 visits, <= 4, none left in the zone; limit {timeout:.0f} s)\n")
    print(f"{'points':>6} {'robots':>6} {'encoding':<8} {'engine':<7} {'states':>14} {'seconds':>8} {'peak MB':>8} "
          f"{'battery':>8} {'risk':>6}  notes")
    largest: dict[tuple[int, str, str], int] = {}
    disagreements = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in points:
            failed: set[tuple[str, str]] = set()
            for k in robots:
                mission = family(n, k, Path(tmp))
                values = {}
                for encoding, engine in METHODS:
                    label = f"{n:>6} {k:>6} {encoding:<8} {engine:<7}"
                    if (encoding, engine) in failed:
                        continue
                    m = measure(amarlc("check", str(mission), "--json", "--encoding", encoding, "--engine", engine),
                                timeout)
                    if m["rc"] not in (0, 1):
                        if engine == "sparse":  # Storm's whole model only grows with the team
                            failed.add((encoding, engine))
                        print(f"{label} {'':>14} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f} {'':>8} {'':>6}  "
                              f"{_failure(m)}", flush=True)
                        continue
                    doc = json.loads(m["stdout"])
                    v = _values(doc)
                    values[(encoding, engine)] = v
                    model = doc["model"]
                    if model["states"] is not None:
                        states = f"{model['states']:,}"
                    else:
                        states = f"({model.get('search_explored', 0):,} seen)"
                    largest[(n, encoding, engine)] = max(k, largest.get((n, encoding, engine), 0))
                    print(f"{label} {states:>14} {m['seconds']:>8.1f} {m['peak_mb']:>8.0f} {v['R1']:>8.6g} "
                          f"{v['R2']:>6.6g}  {_engines(doc)}", flush=True)
                answers = list(values.values())
                if any(abs(a[r] - answers[0][r]) > 1e-6 for a in answers for r in ("R1", "R2")):
                    disagreements.append((n, k, values))
    print("\nLargest team verified within the limit (robots), per ring size:")
    for n in points:
        row = ", ".join(f"{enc} + {'Storm' if eng == 'sparse' else 'search'}: {largest.get((n, enc, eng), 0)}"
                        for enc, eng in METHODS)
        print(f"  {n} points: {row}")
    print(f"Every method that answered gave the same values: {not disagreements}"
          + ("" if not disagreements else f" (differences: {disagreements})"))
    print("states: Storm's reachable states of the whole model; (n seen): states the search engine kept "
          "(the whole model is not built)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-baseline", action="store_true", help="skip Storm on the thesis model (minutes, ~10 GB)")
    ap.add_argument("--family-only", action="store_true")
    ap.add_argument("--damage-only", action="store_true", help="only the tables of missions with damage")
    ap.add_argument("--stochastic-patrol-only", action="store_true",
                    help="only the stochastic patrol table (--damage-points, --robots, --timeout)")
    ap.add_argument("--damage-points", type=int, nargs="*", default=[8, 12])
    ap.add_argument("--damage-baseline", action="store_true",
                    help="measure Storm on map A with damage again (~15 min, ~12 GB) and cache it, then stop")
    ap.add_argument("--points", type=int, nargs="*", default=[6, 8, 12])
    ap.add_argument("--robots", type=int, nargs="*", default=[1, 2, 3, 4, 5, 6])
    ap.add_argument("--timeout", type=float, default=60, help="seconds per patrol run (the issue's goal: 60)")
    ap.add_argument("--map-timeout", type=float, default=1800, help="seconds per map A run")
    args = ap.parse_args()
    if args.damage_baseline:
        print(json.dumps(damage_baseline(args.map_timeout * 2, rerun=True), indent=1))
        return
    print(f"# bench/scale.py on {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start\n",
          flush=True)
    sys.path.insert(0, str(ROOT))
    from bench.damage_examples import damage_examples  # the third table with damage (its own module)

    if args.stochastic_patrol_only:
        stochastic_patrol(args.damage_points, args.robots, args.timeout)
        return
    if args.damage_only:
        map_a_with_damage(args.map_timeout)
        stochastic_patrol(args.damage_points, args.robots, args.timeout)
        damage_examples(args.map_timeout)
        return
    if not args.family_only:
        map_a(not args.no_baseline, args.map_timeout)
        map_a_with_damage(args.map_timeout)
    patrol(args.points, args.robots, args.timeout)
    stochastic_patrol(args.damage_points, args.robots, args.timeout)
    if not args.family_only:
        damage_examples(args.map_timeout)
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end (above {os.cpu_count()}: measured under contention)")


if __name__ == "__main__":
    main()
