"""Adaptive constraints at run time (AMARL-AC, thesis chapter 6): learning in a world that differs from
the domain the masks were verified on, noticing it, and switching to re-verified masks.

`amarlc train MISSION --adapt --world TRUE.domain|TRUE.map`: the learners live in the world built from
the true description; the masks come at first from the mission's own (believed) domain. Per seed,
the loop of the thesis's Figure 6.1, monitor -> backup -> analyse and plan -> execute:

- **monitor**: wherever an agent is, it sees what `belief.py` says it sees; where that differs from
  the belief, the loop raises an alarm (`interface.Watch`) and stops at the end of the episode;
- **backup constraints** (step 5-A): from the step the alarm is raised, every abstract move whose
  route the change affects (its attributes differ in the revised belief, or it is gone) is
  forbidden; the masks' other moves stay. Taking moves out of verified masks keeps every upper bound;
- **analyse and plan**: the revised belief, a Domain value, is verified in a background process while
  learning goes on (the mission read against it, no file written for it: `front.reader.Domains`); the
  mission's own selection sentence picks the policy (Algorithm 7). Each revision is also kept as a
  `.domain` file with a mission that uses it (rev-N/), to read and to replay the verification;
- **execute**: `verify_episodes` episodes later (waiting for the verifier if it is slower) the new
  masks replace the old at an episode boundary, the learned tables carried over by the reuse
  correspondence (`reuse.transfer`, the same world on both sides); if no policy meets the
  requirements, the backup constraints stay and the log says why.

Every event goes to `adaptations.jsonl`. The swap comes a fixed number of episodes after the change
was seen, so a run gives the same numbers for the same seed however long Storm takes (results are
cached by the text verified). Bounds are measured in the true world.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from amarlc.diagnostics import AmarlcError, render_all
from amarlc.experiments import milestones, reuse
from amarlc.experiments.belief import Fact, GraphBelief, GridBelief, GridTruth
from amarlc.experiments.masks import compile_masks, mission_bounds
from amarlc.experiments.report import curves_picture
from amarlc.experiments.revisions import affected, moves_map, role_choices, veto_of
from amarlc.experiments.run import TABLES_LEVEL, RunError, Setup, finish, load_metrics, npz, read_run, using
from amarlc.front.domain import Domain
from amarlc.front.domain_text import domain_text
from amarlc.front.mission import Mission
from amarlc.marl.config import TrainConfig
from amarlc.marl.episodes import Tables, loop_inputs, metric_columns, run_chunk, width_of
from amarlc.marl.interface import NO_MASKS, Watch
from amarlc.marl.world import World, attach_masks, build_world
from amarlc.masks import MaskTable
from amarlc.masks.modes import MaskMode
from amarlc.output import dumps, write_atomic, write_npz

FORMAT = "amarlc-adapt/1"
Belief = GridBelief | GraphBelief


# --- setting up -----------------------------------------------------------------------------------------------


def mission_using(text: str, file: str, domain_path: str) -> str:
    """The mission's text with its `uses "..."` naming another domain file."""
    lines = text.split("\n")
    span = _uses_span(text, file)
    line = lines[span.line - 1]
    lines[span.line - 1] = line[: span.column - 1] + json.dumps(domain_path) + line[span.end_column - 1:]
    return "\n".join(lines)


def _uses_span(text: str, file: str):
    from amarlc.front.mission_syntax import UsesDomain, mission_file
    from amarlc.front.syntax import parse_recovering

    syntax = mission_file(parse_recovering("mission", text, file, what="mission file").tree, file, text)
    source = syntax.header.source if syntax.header is not None else None
    if not isinstance(source, UsesDomain):
        raise RunError(f"'{file}' uses an existing model, not a domain: an adaptive run revises a domain")
    return source.path_span


@dataclass(frozen=True)
class AdaptSetup:
    """An adaptive run's start: the believed mission and domain, the true mission (the mission over the true
    domain: its completion condition and bounds are the true world's) and the true world without masks."""

    mission_file: Path
    mission_text: str
    believed: Domain
    true_mission: Mission
    true_text: str  # the true domain's text (kept in the run folder)
    world: World

    @property
    def truth(self) -> Domain:
        return self.true_mission.domain


def load_setup(mission_path: Path, world_path: Path) -> AdaptSetup:
    """Read the believed mission and the true world (a .domain, or a .map standing for the believed map). The
    true mission is the mission read against the true world, with no file written: the believed map's text
    replaced by the true map's, or the true domain's value given for the believed domain's file."""
    from amarlc.diagnostics import Diagnostic, read_input, without_bom
    from amarlc.front.domain_builder import read_domain, resolve_domain
    from amarlc.front.mission import load_mission
    from amarlc.front.reader import Domains

    text = mission_path.read_text(encoding="utf-8")
    believed = load_mission(mission_path).domain
    if not world_path.exists():
        raise AmarlcError.of(f"no such file: '{world_path}' (--world takes the true world's .domain or .map)", "E0001")
    if world_path.suffix == ".map":
        if believed.grid is None:
            raise RunError(f"--world {world_path}: a map stands for the believed domain's map, and the "
                           f"believed domain '{believed.file}' has none; give a .domain")
        true_text = domain_text(believed, f"the true world: the believed domain over {world_path.name}",
                                {"map": str(world_path.resolve())})  # the record the run folder keeps
        world_map = read_input(world_path, "map file", None)
        if isinstance(world_map, Diagnostic):
            raise AmarlcError([world_map])

        def over_world(path: Path, what: str, span):  # the believed domain's map is the true world's
            same = os.path.normpath(str(path)) == os.path.normpath(believed.grid.file)
            return world_map if same else read_input(path, what, span)

        true = resolve_domain(without_bom(read_input(Path(believed.file), "domain file", None)), believed.file,
                              read=over_world)
        if true.domain is None:
            raise AmarlcError(true.diagnostics)
        sources = Domains({believed.file: true.domain})
    else:
        true = read_domain(world_path.resolve())
        if true.domain is None:
            raise AmarlcError(true.diagnostics)
        true_text = world_path.read_text(encoding="utf-8")
        sources = Domains({believed.file: true.domain})
    true_mission = load_mission(mission_path, sources=sources)
    truth = true_mission.domain
    if [a.name for a in truth.agents] != [a.name for a in believed.agents]:
        raise RunError("the true world's agents differ from the believed domain's: adaptation revises routes, "
                       "risks, costs, flags and rooms, not the team")
    if (truth.grid is None) != (believed.grid is None):
        raise RunError("the believed domain and the true world must both come from maps, or neither")
    world = build_world(true_mission, None, NO_MASKS, mission_bounds(true_mission))
    return AdaptSetup(mission_path, text, believed, true_mission, true_text, world)


def set_up_adaptive(mission_path: Path, world_path: Path, setup: Setup) -> tuple[AdaptSetup, Setup]:
    """The adaptive run of `setup` (run.set_up's, strict masks): the true world with the believed masks on
    it, as the Setup `run.start` writes."""
    if setup.masks != MaskMode.strict or setup.table is None:
        raise RunError("adaptive runs use strict masks (the selected policy's moves): drop --mode and --no-masks")
    state = load_setup(mission_path, world_path)
    belief = belief_of(state.believed)
    domain, passages = belief.domain()
    world = with_masks(state, setup.table, passages)
    return state, dataclasses.replace(setup, world=world, inputs=(*setup.inputs, str(world_path)))


def belief_of(domain: Domain) -> Belief:
    return GridBelief.of(domain) if domain.grid is not None else GraphBelief.of(domain)


def truth_of(state: AdaptSetup):
    return GridTruth.of(state.truth) if state.truth.grid is not None else state.truth


# --- the believed masks on the true world (moves across revisions: revisions.py) -----------------------------


def with_masks(state: AdaptSetup, table: MaskTable, passages: dict, roles: dict[str, str] | None = None) -> World:
    """The true world with a believed domain's strict masks on it (`roles`: world agent -> the table's agent
    whose masks it follows; by default its namesake)."""
    roles = roles or {a: a for a in state.world.agents}
    w = state.world
    return attach_masks(w, table, MaskMode.strict, moves_map(table, passages, w, truth_of(state), roles), roles)


# --- revisions and their verification ------------------------------------------------------------------------


@dataclass(frozen=True)
class Revision:
    """One state of the belief: its number, the belief, and the domain made of it (or why none)."""

    number: int
    belief: Belief
    domain: tuple[Domain, dict] | None
    problem: str | None

    @classmethod
    def of(cls, number: int, belief: Belief) -> "Revision":
        try:
            return cls(number, belief, belief.domain(), None)
        except AmarlcError as exc:
            return cls(number, belief, None, render_all(exc.diagnostics))

    @property
    def text(self) -> str | None:
        return domain_text(self.domain[0]) if self.domain is not None else None


def verify_revision(mission_path: str, domain_file: str, domain: Domain) -> dict:
    """Compile and verify the mission read against a revision's domain (its value given for the mission's domain
    file: no file is read or written for it), in a background process; its masks or why there are none."""
    from amarlc.front.reader import Domains

    start = time.perf_counter()
    try:
        compiled = compile_masks(mission_path, Domains({domain_file: domain}))
    except AmarlcError as exc:
        return {"masks": None, "problem": "the mission cannot be checked on this revision:\n"
                + render_all(exc.diagnostics), "seconds": time.perf_counter() - start}
    except Exception as exc:  # noqa: BLE001 - amarlc's own failure must not end the learning: the backup stays
        return {"masks": None, "problem": f"the verification failed (amarlc's own error, please report it): "
                f"{type(exc).__name__}: {exc}", "seconds": time.perf_counter() - start, "failed": True}
    seconds = time.perf_counter() - start
    if compiled.table is None:
        return {"masks": None, "problem": compiled.problem, "seconds": seconds}
    doc = json.loads(dumps(compiled.document))  # as the cache file keeps it
    return {"masks": doc, "problem": None, "seconds": seconds, "policy": doc.get("policy")}


@dataclass
class _Pending:
    """A revision being verified: from which episode, due at which, and its result once known."""

    revision: Revision
    future: Future | None
    result: dict | None
    began: int
    due: int


# --- one seed --------------------------------------------------------------------------------------------------


class SeedRun:
    """One seed of an adaptive run: the loop of the module docstring, chunk by chunk of episodes."""

    def __init__(self, folder: Path, seed: int, say: Callable[[int, int], None] | None = None):
        run, w0 = read_run(folder)
        info = json.loads((folder / "adapt" / "adapt.json").read_text(encoding="utf-8"))
        self.folder, self.seed, self.say = folder, seed, say
        self.algo = run["algorithm"]
        self.config = TrainConfig.from_dict(run["config"])
        self.state = load_setup(Path(info["mission"]), Path(info["world"]))
        self.truth = truth_of(self.state)
        self.world = w0  # the true world with the masks in force
        self.cols = metric_columns(w0)
        self.here = folder / "adapt" / f"seed-{seed}"
        self.events: list[dict] = []
        self.revision = Revision.of(0, belief_of(self.state.believed))
        self.verified = self.revision  # the revision the masks in force were verified on
        self._watched: tuple | None = None
        self._write_revision(self.revision, -1, [])

    # what the loop watches -----------------------------------------------------------------------------------
    def _views(self) -> list[tuple[str, list[Fact]]]:
        """Every place of the true world whose view differs from the current belief, with what differs."""
        c, belief = self.config, self.revision.belief
        out = []
        for place in self.world.locations:
            if isinstance(belief, GridBelief) and place not in self.truth.views:
                continue
            facts = belief.facts(self.truth, place, bool(c.perceive_risk), bool(c.perceive_flags))
            if facts:
                out.append((place, facts))
        return out

    def _watch(self) -> tuple[Watch, list[tuple[str, list[Fact]]]]:
        """The loop's alarms for the current belief and masks (fresh copies of the arrays the loop changes)."""
        key = (self.revision.number, self.verified.number)
        if self._watched is None or self._watched[0] != key:
            self._watched = (key, *self._new_watch())
        _, watch, every = self._watched
        return watch._replace(veto=watch.veto.copy(), raised=watch.raised.copy()), every

    def _new_watch(self) -> tuple[Watch, list[tuple[str, list[Fact]]]]:
        w = self.world
        n, N, A = w.n_agents, w.succ.shape[1], w.route_target.shape[1]
        alarms = self._views()
        crossings = []
        if isinstance(self.revision.belief, GraphBelief):
            for key in sorted({name for names in w.action_names for name in names[1:]}):
                facts = self.revision.belief.crossing_facts(self.truth, key)
                if facts:
                    crossings.append((f"crossing {key}", facts))
        every = alarms + crossings
        seen = np.full((n, N), -1, np.int64)
        crossed = np.full((n, A), -1, np.int64)
        vetoes = np.zeros((max(1, len(every)), n, A), np.int8)
        for a, (place, facts) in enumerate(every):
            if a < len(alarms):
                loc = w.locations.index(place)
                seen[w.node_loc == loc] = a
            else:
                key = place.split(" ", 1)[1]
                for i in range(n):
                    if key in w.action_names[i]:
                        crossed[i, w.action_names[i].index(key)] = a
            after = Revision.of(-1, self.revision.belief.apply(facts))
            vetoes[a] = veto_of(w, self.truth, affected(self.verified.domain, after.domain))
        backup = veto_of(w, self.truth, affected(self.verified.domain, self.revision.domain))
        return Watch(seen, crossed, vetoes, backup, np.full(max(1, len(every)), -1, np.int64), True), every

    # files and events ----------------------------------------------------------------------------------------
    def _event(self, **what) -> None:
        self.events.append({"seed": self.seed, **what})

    def _write_revision(self, rev: Revision, episode: int, facts: list[Fact]) -> Path:
        folder = self.here / f"rev-{rev.number}"
        lines = [f"revision {rev.number} of the believed domain (seed {self.seed}"
                 + (f", after episode {episode})" if episode >= 0 else ", as given)")]
        lines += [f"seen: {f.text}" for f in facts]
        if rev.domain is not None:
            write_atomic(folder / "domain.domain", domain_text(rev.domain[0], "\n".join(lines)))
        else:
            write_atomic(folder / "domain.domain", "\n".join(f"# {x}" for x in lines + ["no domain:", *(
                rev.problem or "").splitlines()]) + "\n")
        if isinstance(rev.belief, GridBelief):
            write_atomic(folder / "believed.map", rev.belief.map_file(header="\n".join(lines)))
        write_atomic(folder / "mission.req", mission_using(self.state.mission_text, str(self.state.mission_file),
                                                           "domain.domain"))
        return folder / "mission.req"

    def _cached(self, rev: Revision) -> tuple[Path, dict | None]:
        key = hashlib.sha256((rev.text + "\n" + self.state.mission_text).encode("utf-8")).hexdigest()[:24]
        path = self.folder / "adapt" / "cache" / f"{key}.json"
        return path, json.loads(path.read_text(encoding="utf-8")) if path.exists() else None

    # the loop ---------------------------------------------------------------------------------------------------
    def run(self) -> None:
        c = self.config
        E = c.episodes
        metrics = np.zeros((E, len(self.cols)))
        tables = Tables(self.algo, width_of(self.world, self.algo))
        greedy: list[dict] = []
        pending: _Pending | None = None
        e = 0
        with ProcessPoolExecutor(1, mp_context=_spawn()) as pool:
            while e < E:
                if c.greedy_every and e % c.greedy_every == 0:
                    greedy.append(self._greedy(tables, e))
                stop = min(E, (e // c.greedy_every + 1) * c.greedy_every if c.greedy_every else E)
                if pending is not None:
                    stop = min(stop, pending.due)
                watch, alarms = self._watch()
                inputs = loop_inputs(self.world, self.algo, c, watch)
                e = run_chunk(inputs, tables, self.seed, e, stop, True, metrics[e:stop])
                raised = [alarms[a] for a in np.flatnonzero(watch.raised[: len(alarms)] >= 0)]
                if raised:
                    pending = self._revise(raised, e, pool, pending)
                if pending is not None and e >= pending.due:
                    tables = self._settle(pending, tables, e)
                    pending = None
                if self.say:
                    self.say(self.seed, e)
            if c.greedy_every:
                greedy.append(self._greedy(tables, E))
        # a seed's final tables as run.train_seed writes them (zlib's level 1: run.TABLES_LEVEL)
        write_npz(self.folder / "tables" / f"seed-{self.seed}.npz",
                  {**tables.arrays(), "metrics": metrics, "seed": np.array(self.seed)}, level=TABLES_LEVEL)
        write_atomic(self.here / "world.npz", npz({**self.world.arrays(), "veto": self._watch()[0].veto}))
        write_atomic(self.here / "greedy.json", dumps({"every": c.greedy_every, "episodes": c.greedy_episodes,
                                                       "checks": greedy}))
        self._event(event="end", episode=E, revision=self.revision.number, masks_revision=self.verified.number,
                    differences_left=self._left())
        write_atomic(self.here / "events.jsonl", "".join(json.dumps(x, sort_keys=True) + "\n" for x in self.events))

    def _greedy(self, tables: Tables, e: int) -> dict:
        w = self.world
        watch, _ = self._watch()
        quiet = Watch(np.full_like(watch.seen, -1), np.full_like(watch.crossed, -1), watch.veto_of, watch.veto.copy(),
                      np.full_like(watch.raised, -1), False)
        inputs = loop_inputs(w, self.algo, self.config, quiet)
        return {"episode": e, **milestones.greedy_check(inputs, tables, self.seed, self.config.greedy_episodes,
                                                         self.cols)}

    def _revise(self, raised, e: int, pool, pending):
        """Apply what was seen; write the revision; start verifying it (or take the cached result)."""
        facts = [f for _, fs in raised for f in fs]
        rev = Revision.of(self.revision.number + 1, self.revision.belief.apply(facts))
        previous = self.revision
        self.revision = rev
        path = self._write_revision(rev, e - 1, facts)
        same = rev.text is not None and rev.text == previous.text
        backup = veto_of(self.world, self.truth, affected(self.verified.domain, rev.domain))
        self._event(event="observed", episode=e - 1, seen_from=[p for p, _ in raised], facts=[f.text for f in facts],
                    revision=rev.number, domain=str(path.parent / "domain.domain"),
                    abstract_domain_changed=not same,
                    backup_forbids=sorted(f"{self.world.agents[i]}: {self.world.action_names[i][j]}"
                                          for i, j in zip(*np.nonzero(backup))))
        if same:
            return pending
        if pending is not None:
            if pending.future is not None:
                pending.future.cancel()
            self._event(event="superseded", episode=e - 1, revision=pending.revision.number, by=rev.number)
        if rev.domain is None:
            return _Pending(rev, None, {"masks": None, "problem": rev.problem, "seconds": 0.0}, e, e)
        _, hit = self._cached(rev)
        future = None if hit is not None else pool.submit(verify_revision, str(self.state.mission_file),
                                                          self.state.believed.file, rev.domain[0])
        return _Pending(rev, future, hit, e, e + self.config.verify_episodes)

    def _settle(self, pending: _Pending, tables: Tables, e: int) -> Tables:
        """The verification is due: swap masks, or keep the backup constraints and say why."""
        rev, future, result, began = pending.revision, pending.future, pending.result, pending.began
        waited = time.perf_counter()
        cached = result is not None
        if result is None:
            result = future.result()
            if not result.get("failed"):  # a failure of amarlc's own is not the revision's answer: not kept
                write_atomic(self._cached(rev)[0], dumps(result))
        waited = time.perf_counter() - waited
        common = {"episode": e, "revision": rev.number, "verify_seconds": round(result["seconds"], 3),
                  "cached": cached, "learned_episodes_meanwhile": e - began,
                  "waited_seconds": round(waited, 3) if not cached else 0.0}
        if result["masks"] is None:
            self._event(event="kept backup", why=result["problem"], **common)
            return tables
        table = MaskTable.from_document(result["masks"])
        # interchangeable agents keep the roles they learned: the assignment keeping the most moves
        options = []
        for roles in role_choices(rev.domain[0]):
            candidate = with_masks(self.state, table, rev.domain[1], roles)
            kept = sum(len(c.kept) for c in reuse.compare(self.world, candidate))
            options.append((-kept, len(options), roles, candidate))
        _, _, roles, new_world = min(options, key=lambda o: o[:2])
        new_tables, report = reuse.transfer(self.world, tables, new_world, self.algo)
        self._event(event="swapped", policy=result.get("policy"), masks_from_revision=rev.number,
                    moves={a.agent: list(a.new_moves) for a in reuse.compare(self.world, new_world)},
                    roles={a: r for a, r in roles.items() if a != r}, carried=[r.document() for r in report],
                    **common)
        self.world, self.verified = new_world, rev
        return new_tables

    def _left(self) -> list[str]:
        """What still differs between the truth and the final belief: never seen, or not perceivable."""
        belief, c = self.revision.belief, self.config
        out = []
        for place in self.world.locations:
            if isinstance(belief, GridBelief) and place not in self.truth.views:
                continue
            seen = {f.text for f in belief.facts(self.truth, place, bool(c.perceive_risk), bool(c.perceive_flags))}
            for f in belief.facts(self.truth, place, True, True):
                out.append(f"{f.text} ({'not seen' if f.text in seen else 'not perceivable'})")
        return sorted(set(out))


def _spawn():
    import multiprocessing as mp

    return mp.get_context("spawn")


# --- the whole run --------------------------------------------------------------------------------------------


def write_setup(folder: Path, state: AdaptSetup, world_path: Path) -> None:
    """adapt/adapt.json (what the seeds read) and the true world's domain text."""
    write_atomic(folder / "adapt" / "adapt.json", dumps({
        "format": FORMAT, "mission": str(state.mission_file.resolve()), "world": str(world_path.resolve()),
        "believed_domain": state.believed.file, "true_domain": "adapt/true.domain"}))
    write_atomic(folder / "adapt" / "true.domain", state.true_text)


def _worker(args) -> int:
    folder, seed = args
    SeedRun(Path(folder), seed).run()
    return seed


def train(folder: Path, seeds: list[int], jobs: int = 1, progress: Callable[[int, int], None] | None = None) -> dict:
    """Train every seed adaptively (seeds in `jobs` processes), then the run's files, adaptations.jsonl and the
    curves with the adaptations marked."""
    with using(folder):
        if jobs <= 1 or len(seeds) == 1:
            for s in seeds:
                SeedRun(folder, s, progress).run()
        else:
            with ProcessPoolExecutor(min(jobs, len(seeds)), mp_context=_spawn()) as pool:
                for s in pool.map(_worker, [(str(folder), s) for s in seeds]):
                    if progress:
                        progress(s, TrainConfig.from_dict(read_run(folder)[0]["config"]).episodes)
        lines = []
        for s in seeds:
            lines.append((folder / "adapt" / f"seed-{s}" / "events.jsonl").read_text(encoding="utf-8"))
        write_atomic(folder / "adaptations.jsonl", "".join(lines))
        summary = finish(folder)
        redraw_curves(folder)
    return summary


def events(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "adaptations.jsonl").read_text(encoding="utf-8").splitlines()]


def redraw_curves(folder: Path) -> None:
    """curves.png with a mark where each seed saw a change and where it swapped masks."""
    run, w = read_run(folder)
    seeds, m, cols = load_metrics(folder, run, w)
    marks = {"change seen": [], "masks swapped": []}
    for x in events(folder):
        if x["event"] == "observed" and x["abstract_domain_changed"]:
            marks["change seen"].append(x["episode"])
        elif x["event"] == "swapped":
            marks["masks swapped"].append(x["episode"])
    write_atomic(folder / "curves.png", curves_picture(run, w, m, cols, marks))


def summary_text(folder: Path) -> str:
    """The adaptations, for people: per seed, what was seen and what was done."""
    lines = []
    for x in events(folder):
        seed = f"seed {x['seed']}, episode {x['episode']}: "
        if x["event"] == "observed" and x["abstract_domain_changed"]:
            lines.append(seed + f"saw {len(x['facts'])} change(s) from {', '.join(x['seen_from'])}; revision "
                         f"{x['revision']}" + (f"; backup forbids {', '.join(x['backup_forbids'])}"
                                               if x["backup_forbids"] else ""))
        elif x["event"] == "swapped":
            values = (x.get("policy") or {}).get("values", {})
            lines.append(seed + f"masks of revision {x['revision']} in force (policy "
                         f"{(x.get('policy') or {}).get('id', '?')} {values}; verified in {x['verify_seconds']:.1f} s"
                         f"{', cached' if x['cached'] else ''})")
        elif x["event"] == "kept backup":
            why = (x["why"] or "").strip().splitlines()
            # the first diagnostic's message, without its location (the revision's files are named in the log)
            error = next((line.split(": ", 1)[1] for line in why if "error[" in line and ": " in line), None)
            lines.append(seed + f"revision {x['revision']} gives no masks; backup constraints stay: "
                         f"{error or (why[0] if why else '')}")
        elif x["event"] == "end" and x["differences_left"]:
            lines.append(seed + f"the world still differs from the belief in {len(x['differences_left'])} way(s): "
                         + "; ".join(x["differences_left"][:3]) + (" ..." if len(x["differences_left"]) > 3 else ""))
    return "\n".join(lines)
