"""Agent-steps per second of amarlc's runner against a minimal plain-Python loop (issue 26).

    python bench/runner.py [--quick] [--mission M ...] [--algo A ...] [--from 2000] [--to 200000]
                           [--plain-episodes 300] [--plain-runs 3] [--repeats 5] [--seeds-table]
                           [--seeds-only] [--seeds-runs 8x50000] [--seeds-algo A ...] [--seeds-repeats 2]

For every world (default: the search-rescue grid, `examples/search-rescue/mission-map.req`, and map B,
`examples/map-b/mission.req`) x algorithm (IQL, Team-Q, WoLF-PHC) x masks (strict, none) it prints:

- end to end: `amarlc train` as a user runs it (one seed, `--masks` from one `amarlc compile` of the
  mission, so Storm is not timed), its marginal rate between `--from` and `--to` episodes:
  (agent-steps(to) - agent-steps(from)) / (seconds(to) - seconds(from)), so that start-up (imports,
  numba's cache, the picture) cancels out. The span must hold seconds of the loop's work: between 2,000 and
  12,000 episodes the grid's extra work is a few hundredths of a second, less than `amarlc train`'s start-up
  varies (a difference that is not positive prints nan);
- loop only: `episodes.run_chunk` in this process over the same episodes (from..to, after 0..from, untimed),
  tables as they grow, no checkpoints and no files;
- plain loop: the baseline, `plain_iql` below: independent Q-learning without masks on the row's world
  (the grid's rows: the walled grid; map B's: map B's graph, its routes and its richer completion
  condition, so that the plain loop is slower there), with the same rewards, schedule and hyperparameters,
  written the way one writes it in plain Python (lists, a dict of rows, `random`, one Python iteration per
  agent-step), `--plain-episodes` episodes. The same baseline serves every algorithm and mask mode of a world
  (IQL unmasked is the least work per step), so the ratios are lower bounds.

Each row is measured in `--repeats` rounds; a round runs the plain loop `--plain-runs` times, the loop alone
once and `amarlc train` at both lengths, one after another, so that a change in the machine's load falls on
all three. A figure is the best of its rounds (the least CPU time; for end to end the least seconds of each
length), printed with the least and the most of the rounds (for end to end, the rounds' own pairs); the
ratios are best over best, and in parentheses median over median. Best, not median: contention on a shared
machine only ever adds time (caches, memory bandwidth and the core shared with other work), so the least
time is the nearest to the undisturbed cost, and taking it on both sides keeps a ratio from following the
load (the plain loop ran at 82-450 k agent-steps per second one run to the next when measured once). Every
row prints the load average at its start and end.

Goals (issue 26): end to end at least 20x the plain loop, loop only at least 50x. The three rates are
per CPU second (user + system) of the process doing the work (`amarlc train`'s own process; this one
for the loop and the plain loop), which other work on a shared machine distorts far less than the
wall clock (the start-up of `amarlc train` varies by seconds under load, more than the ten thousand
episodes between --from and --to take); `--wall` uses the wall clock instead.

`--levels` (alone: no other table) prints, per row, the CPU seconds and the size of the final tables' file
(`tables/seed-K.npz` of one seed of `--to` episodes: its tables, metrics and seed) stored uncompressed and at zlib
levels 1, 2, 3 and 6 (the default), the least of three builds each, every array read back checked against the
default level's: what `run.TABLES_LEVEL` was chosen by.

`--seeds-table` (or `--seeds-only`, without the table above) adds, per world and algorithm of `--seeds-algo`
(default IQL and Team-Q), `amarlc train --seeds N` under strict masks one seed after another, in two processes
(`--jobs 2`) and as one batch in two threads (`--jobs 2 --batch`), for each SEEDSxEPISODES of `--seeds-runs`
(default 8x50000): wall seconds (what parallel work is for) with the CPU seconds of every process of the run, the
ratios, and the load average (on a shared machine a process gets its share of the cores: with Linux's autogroups,
every session's share, however many threads or processes it runs); the three runs' metrics.csv must be byte for
byte the same. Then the loop alone for the same runs and algorithms, strict masks and none, in one and in two
threads, with the cores the process was given.
"""

from __future__ import annotations

import argparse
import csv
import random
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from amarlc.experiments import run  # noqa: E402
from amarlc.ir.cond_program import (  # noqa: E402
    AT_COUNT_AT,
    AT_COUNT_DAMAGED,
    AT_FLAGS,
    AT_TRUE,
    AT_VISITED,
    CMP_AT_LEAST,
    CMP_AT_MOST,
    OP_AND,
    OP_ATOM,
    OP_NOT,
)
from amarlc.marl.config import TrainConfig  # noqa: E402
from amarlc.marl.episodes import Tables, loop_inputs, metric_columns, run_chunk, width_of  # noqa: E402

WORLDS = {"search-rescue grid": "examples/search-rescue/mission-map.req", "map B": "examples/map-b/mission.req"}
ALGORITHMS = ("iql", "teamq", "wolf")


# --- the baseline --------------------------------------------------------------------------------------------------


def plain_iql(w, config: TrainConfig, episodes: int, seed: int) -> tuple[int, list[float]]:
    """Independent Q-learning without masks in plain Python: returns (agent-steps, battery left per episode).
    The world's arrays become nested lists once; a state is (agent, node, progress), progress one integer
    (visits up to what the mission needs, then the flags), kept up to date as the loop goes."""
    rng = random.Random(seed)
    rand, choice = rng.random, rng.choice
    n, K, L = w.n_agents, w.n_actions, len(w.locations)
    succ, battery, arrive = w.succ.tolist(), w.battery.tolist(), w.arrive.tolist()
    target, flags, need = w.route_target.tolist(), w.node_flags.tolist(), [int(x) for x in w.need]
    node_loc = w.node_loc.tolist()
    legal = []
    for i in range(n):
        rows = []
        for u in range(succ[i].__len__()):
            moves = [k for k in range(K) if succ[i][u][k] >= 0]
            if w.must_move and len(moves) > 1:
                moves.remove(0)  # agents must move: no staying where a move is possible
            rows.append(moves)
        legal.append(rows)
    vstride, s = [0] * L, 1
    for loc in range(L):
        if need[loc] > 0:
            vstride[loc], s = s, s * (need[loc] + 1)
    fstride = s
    ops = [(int(op), int(arg)) for op, arg in w.cond_ops]
    atoms = [tuple(int(x) for x in a) for a in w.atoms]
    alpha, gamma, idle, flag_reward = config.alpha, config.gamma, config.idle_battery, config.flag_reward
    weight, complete_reward = config.battery_weight, config.complete_reward
    Q: dict[tuple, list[float]] = {}
    zeros = [0.0] * K
    steps_total, batteries = 0, []

    def holds(visits, collected, node) -> bool:
        stack: list[bool] = []
        for op, arg in ops:
            if op == OP_ATOM:
                kind, a, b, cmp, m = atoms[arg]
                if kind == AT_VISITED:
                    stack.append(visits[a] >= m)
                elif kind == AT_FLAGS:
                    stack.append(bin(collected & a).count("1") >= m)
                elif kind == AT_COUNT_AT or kind == AT_COUNT_DAMAGED:
                    c = sum(1 for i in range(n) if (a >> i) & 1 and (b >> node_loc[i][node[i]]) & 1) \
                        if kind == AT_COUNT_AT else 0
                    stack.append(c >= m if cmp == CMP_AT_LEAST else c <= m if cmp == CMP_AT_MOST else c == m)
                else:
                    stack.append(kind == AT_TRUE)
            elif op == OP_NOT:
                stack.append(not stack.pop())
            else:
                args = [stack.pop() for _ in range(arg)]
                stack.append(all(args) if op == OP_AND else any(args))
        return stack[0]

    for e in range(episodes):
        eps = config.epsilon_end + (config.epsilon_start - config.epsilon_end) * max(
            0.0, 1 - e / max(1.0, config.epsilon_fraction * config.episodes))
        node = [int(x) for x in w.start]
        active = [True] * n
        left = [config.battery] * n
        visits, last = [0] * L, [0] * L
        collected, prog = 0, 0
        states = [(i, node[i], 0) for i in range(n)]
        acts = [0] * n
        for t in range(config.max_steps):
            acted = active[:]
            rewards = [0.0] * n
            for i in range(n):
                if acted[i]:
                    options = legal[i][node[i]]
                    if rand() < eps:
                        acts[i] = choice(options)
                    else:
                        q = Q.get(states[i], zeros)
                        best = max(q[k] for k in options)
                        acts[i] = choice([k for k in options if q[k] == best])
            for i in range(n):
                if not acted[i]:
                    continue
                u, k = node[i], acts[i]
                v = succ[i][u][k]
                steps_total += 1
                used = idle if (v == u and k == 0) else battery[i][u][k]
                left[i] -= used
                rewards[i] -= weight * used
                node[i] = v
                j = arrive[i][u][k]
                if j > 0:
                    loc = target[i][j]
                    before = visits[loc]
                    visits[loc] += 1
                    if need[loc] > 0 and before < need[loc]:
                        rewards[i] += (t + 1 - last[loc]) / (before + 1)
                        prog += vstride[loc]
                    last[loc] = t + 1
                fresh = flags[i][v] & ~collected
                if fresh:
                    collected |= fresh
                    prog += fresh * fstride
                    rewards[i] += flag_reward * bin(fresh).count("1")
                if left[i] <= 1e-9 and used > 0:
                    left[i] = 0.0
                    active[i] = False
            complete = holds(visits, collected, node)
            finished = complete or not any(active)
            for i in range(n):
                if not acted[i]:
                    continue
                r = rewards[i] + (complete_reward if complete else 0.0)
                s2 = (i, node[i], prog)
                if not (finished or not active[i]):
                    q2 = Q.get(s2, zeros)
                    r += gamma * max(q2[k] for k in legal[i][node[i]])
                q = Q.get(states[i])
                if q is None:
                    q = Q[states[i]] = [0.0] * K
                q[acts[i]] += alpha * (r - q[acts[i]])
                states[i] = s2
            if finished:
                break
        batteries.append(sum(left))
    return steps_total, batteries


CLOCK = time.process_time  # --wall: time.perf_counter


def child_seconds() -> float:
    """CPU seconds of the child processes waited for so far (--wall: the wall clock)."""
    if CLOCK is time.perf_counter:
        return time.perf_counter()
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def plain_rate(w, episodes: int) -> float:
    t0 = CLOCK()
    steps, _ = plain_iql(w, TrainConfig(episodes=episodes), episodes, 0)
    return steps / (CLOCK() - t0)


# --- the runner ------------------------------------------------------------------------------------------------


def loop_warm(w, algo: str) -> None:
    """numba's cache loaded for the loop's types (a first call), so that no timed call pays for it."""
    cols = len(metric_columns(w))
    run_chunk(loop_inputs(w, algo, TrainConfig(episodes=10)), Tables(algo, width_of(w, algo)), 99, 0, 1, True,
              np.zeros((1, cols)))


def loop_rate(w, algo: str, first: int, last: int) -> float:
    """Agent-steps per second of the compiled loop over episodes first..last-1 (after 0..first-1, untimed)."""
    config = TrainConfig(episodes=last)
    inputs = loop_inputs(w, algo, config)
    cols = len(metric_columns(w))
    tables = Tables(algo, width_of(w, algo))
    m = np.zeros((last, cols))
    run_chunk(inputs, tables, 0, 0, first, True, m[:first])
    t0 = CLOCK()
    run_chunk(inputs, tables, 0, first, last, True, m[first:])
    return m[first:, 0].sum() / (CLOCK() - t0)


def train_once(mission: str, masks: str | None, algo: str, episodes: int, out: Path, *extra: str,
               cpu: bool = True) -> tuple[float, int]:
    """Seconds (CPU, or wall with `cpu` False) and agent-steps of one `amarlc train` (a fresh process)."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "amarlc", "-q", "train", mission, "--algo", algo, "--episodes", str(episodes),
           "-o", str(out), *(["--masks", masks] if masks else ["--no-masks"]), *extra]
    if "--seeds" not in extra:
        cmd += ["--seeds", "1"]
    t0 = child_seconds() if cpu else time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    seconds = (child_seconds() if cpu else time.perf_counter()) - t0
    with open(out / "metrics.csv") as f:
        steps = sum(int(r["steps"]) for r in csv.DictReader(f))
    return seconds, steps


class Samples:
    """Rates measured in turns; `best` is the highest (the least CPU time: contention on a shared machine only
    ever adds time, so the least is the nearest to the undisturbed cost, for both sides of a ratio alike)."""

    def __init__(self) -> None:
        self.rates: list[float] = []

    def add(self, rate: float) -> None:
        self.rates.append(rate)

    @property
    def best(self) -> float:
        return max(self.rates) if self.rates else float("nan")

    @property
    def median(self) -> float:
        return float(np.median(self.rates)) if self.rates else float("nan")

    def cell(self, unit: float, suffix: str, digits: int) -> str:
        if not self.rates:
            return "-"
        lo, hi = min(self.rates) / unit, max(self.rates) / unit
        return f"{self.best / unit:.{digits}f} {suffix} [{lo:.{digits}f}-{hi:.{digits}f}]"


class Marginal(Samples):
    """`amarlc train`'s marginal rate: (steps(to) - steps(from)) / (seconds(to) - seconds(from)). `best` takes
    the least seconds of each length (the least of a difference would pick a disturbed short run); the spread
    is that of the rounds' own pairs (a pair run back to back under the same load)."""

    def __init__(self) -> None:
        super().__init__()
        self.short: list[float] = []
        self.long: list[float] = []
        self.steps = 0

    def pair(self, s1: float, n1: int, s2: float, n2: int) -> None:
        self.short.append(s1)
        self.long.append(s2)
        self.steps = n2 - n1
        self.add((n2 - n1) / (s2 - s1) if s2 > s1 else float("nan"))

    @property
    def best(self) -> float:
        if not self.short:
            return float("nan")
        d = min(self.long) - min(self.short)
        return self.steps / d if d > 0 else float("nan")  # nan: start-up varied more than the runs differ

    @property
    def median(self) -> float:
        if not self.short:
            return float("nan")
        d = float(np.median(self.long) - np.median(self.short))
        return self.steps / d if d > 0 else float("nan")


def measure_row(setup_world, free_world, mission: str, masks: str | None, algo: str, args, tmp: Path
                ) -> tuple[Marginal, Samples, Samples]:
    """One row's three figures, measured in `args.repeats` rounds, each round the plain loop (`args.plain_runs`
    times), the loop alone and `amarlc train` at both lengths, one after another: a change in the machine's load
    falls on all three."""
    loop_warm(setup_world, algo)
    if not args.quick:
        # numba's cache filled for these types: `first` episodes, so that the tables grow once (growing compiles
        # `index_fill`), else the first timed run pays for a compile
        train_once(mission, masks, algo, args.first, tmp / "e2e")
    e2e, loop, plain = Marginal(), Samples(), Samples()
    for _ in range(args.repeats):
        for _ in range(args.plain_runs):
            plain.add(plain_rate(free_world, args.plain_episodes))
        loop.add(loop_rate(setup_world, algo, args.first, args.last))
        if not args.quick:
            s1, n1 = train_once(mission, masks, algo, args.first, tmp / "e2e")
            s2, n2 = train_once(mission, masks, algo, args.last, tmp / "e2e")
            e2e.pair(s1, n1, s2, n2)
    return e2e, loop, plain


def compile_masks(mission: str, tmp: Path) -> str:
    out = tmp / ("masks-" + Path(mission).parent.name)
    subprocess.run([sys.executable, "-m", "amarlc", "-q", "compile", mission, "-o", str(out)], check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    return str(out)


def train_timed(mission: str, masks: str | None, algo: str, episodes: int, seeds: int, out: Path, *extra: str
                ) -> tuple[float, float, bytes]:
    """Wall and CPU seconds (every process of the run: `amarlc train` and the workers it starts) of one `amarlc
    train --seeds N`, and its metrics.csv."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "amarlc", "-q", "train", mission, "--algo", algo, "--episodes", str(episodes),
           "--seeds", str(seeds), "-o", str(out), *(["--masks", masks] if masks else ["--no-masks"]), *extra]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime), (out / "metrics.csv").read_bytes()


MODES = {"one after another": (), "--jobs 2 (processes)": ("--jobs", "2"),
         "--jobs 2 --batch (threads)": ("--jobs", "2", "--batch")}


def load() -> str:
    return " ".join(f"{x:.1f}" for x in __import__("os").getloadavg())


def seeds_table(mission: str, masks: str, algo: str, tmp: Path, runs: list[tuple[int, int]], repeats: int) -> None:
    """`amarlc train --seeds N` of `algo` under strict masks one seed after another, in two processes and as a batch
    in two threads: wall seconds (CPU seconds of every process of the run), each the least of `repeats` runs (the
    modes taking turns, so that a change in the machine's load falls on all three); the runs' metrics.csv must be
    byte for byte the same."""
    print(f"\n{algo} (strict masks) on {mission}: `amarlc train --seeds N`, wall seconds (CPU seconds), the least of "
          f"{repeats}; ratios of wall seconds")
    print("| seeds x episodes | " + " | ".join(MODES) + " | one after another / batch | processes / batch "
          "| load average |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for seeds, episodes in runs:
        before = load()
        walls, cpus, csvs = [float("inf")] * len(MODES), [0.0] * len(MODES), set()
        for _ in range(repeats):
            for k, extra in enumerate(MODES.values()):
                wall, cpu, text = train_timed(mission, masks, algo, episodes, seeds, tmp / "seeds", *extra)
                if wall < walls[k]:
                    walls[k], cpus[k] = wall, cpu
                csvs.add(text)
        assert len(csvs) == 1, "the modes' metrics.csv differ"
        print(f"| {seeds} x {episodes:,} | " + " | ".join(f"{w:.1f} ({c:.1f})" for w, c in zip(walls, cpus))
              + f" | {walls[0] / walls[2]:.2f} | {walls[1] / walls[2]:.2f} | {before} -> {load()} |", flush=True)


def batch_loop_table(mission: str, masks: str | None, mode: str, algo: str, seeds: int, episodes: int,
                     repeats: int) -> None:
    """The loop alone (`episodes.run_chunk`, in this process) for `seeds` seeds: one after another and in two
    threads (what `--batch` runs), wall and CPU seconds: whether the threads run side by side (CPU seconds over
    wall seconds: the cores the process was given); the least of `repeats`, taking turns."""
    from concurrent.futures import ThreadPoolExecutor

    w = run.set_up(mission, masks if mode != "none" else None, mode).world
    inputs = loop_inputs(w, algo, TrainConfig(episodes=episodes))
    cols = len(metric_columns(w))

    def one(seed: int) -> float:
        m = np.zeros((episodes, cols))
        run_chunk(inputs, Tables(algo, width_of(w, algo)), seed, 0, episodes, True, m)
        return float(m[:, 0].sum())

    run_chunk(inputs, Tables(algo, width_of(w, algo)), 99, 0, 10, True, np.zeros((10, cols)))  # numba's cache
    out = [(float("inf"), 0.0, 0.0, "")] * 2
    for _ in range(repeats):
        for k, threads in enumerate((1, 2)):
            before = load()
            t0, c0 = time.perf_counter(), time.process_time()
            if threads == 1:
                steps = sum(one(s) for s in range(seeds))
            else:
                with ThreadPoolExecutor(threads) as pool:
                    steps = sum(pool.map(one, range(seeds)))
            wall = time.perf_counter() - t0
            if wall < out[k][0]:
                out[k] = (wall, time.process_time() - c0, steps, before)
    (w1, c1, n, l1), (w2, c2, _, l2) = out
    print(f"| {Path(mission).parent.name} | {algo} | {mode} | {seeds} x {episodes:,} "
          f"| {w1:.2f} ({c1:.2f}, {c1 / w1:.2f} cores) | {w2:.2f} ({c2:.2f}, {c2 / w2:.2f} cores) | {w1 / w2:.2f} | {n / c1 / 1e6:.1f} M | {l1} / {l2} |",
          flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mission", action="append", help="a mission file (default: the grid and map B)")
    ap.add_argument("--algo", action="append", choices=ALGORITHMS)
    ap.add_argument("--from", dest="first", type=int, default=2000)
    ap.add_argument("--to", dest="last", type=int, default=200000)
    ap.add_argument("--plain-episodes", type=int, default=300)
    ap.add_argument("--plain-runs", type=int, default=3, help="the plain loop's runs in each round")
    ap.add_argument("--repeats", type=int, default=5, help="rounds a row (plain loop, loop only, end to end)")
    ap.add_argument("--quick", action="store_true", help="loop only and plain loop (no `amarlc train`)")
    ap.add_argument("--seeds-table", action="store_true", help="add the seeds table (one after another, "
                    "processes, batch) and the batch's loop-only table")
    ap.add_argument("--seeds-runs", default="8x50000", help="the seeds table's runs, SEEDSxEPISODES,...")
    ap.add_argument("--seeds-algo", action="append", choices=ALGORITHMS, help="the seeds tables' algorithms "
                    "(default: IQL and Team-Q)")
    ap.add_argument("--seeds-only", action="store_true", help="only the seeds tables (no rates table)")
    ap.add_argument("--seeds-repeats", type=int, default=2, help="the seeds table's runs: the least of so many")
    ap.add_argument("--wall", action="store_true", help="wall-clock seconds instead of CPU seconds")
    ap.add_argument("--levels", action="store_true", help="only the final tables' compression levels table")
    args = ap.parse_args()
    global CLOCK
    if args.wall:
        CLOCK = time.perf_counter
    missions = {Path(m).parent.name: m for m in args.mission} if args.mission else WORLDS
    algos = args.algo or ALGORITHMS
    runs = [tuple(int(x) for x in r.split("x")) for r in args.seeds_runs.split(",")]
    with tempfile.TemporaryDirectory(prefix="amarlc-bench-") as d:
        tmp = Path(d)
        masks_of = {name: compile_masks(mission, tmp) for name, mission in missions.items()}
        if args.levels:
            levels_table(missions, masks_of, algos, args.last)
            return
        if not args.seeds_only:
            rates_table(args, missions, masks_of, algos, tmp)
        if args.seeds_table or args.seeds_only:
            seeds_algos = args.seeds_algo or ("iql", "teamq")
            for name, mission in missions.items():
                for algo in seeds_algos:
                    seeds_table(mission, masks_of[name], algo, tmp, runs, args.seeds_repeats)
            print("\nThe loop alone (`episodes.run_chunk` in this process), one seed after another and in two "
                  "threads (what --batch runs): wall seconds (CPU seconds, the cores the process was given), "
                  "and the loop's agent-steps per CPU second one after another")
            print("| world | algorithm | masks | seeds x episodes | one after another | two threads | wall ratio "
                  "| rate | load average |")
            print("|---|---|---|---|---:|---:|---:|---:|---|")
            for name, mission in missions.items():
                for algo in seeds_algos:
                    for mode in ("strict", "none"):
                        for seeds, episodes in runs:
                            batch_loop_table(mission, masks_of[name], mode, algo, seeds, episodes,
                                             args.seeds_repeats)


def rates_table(args, missions: dict[str, str], masks_of: dict[str, str], algos, tmp: Path) -> None:
    print(f"agent-steps per {'wall' if args.wall else 'CPU'} second; end to end and loop only: marginal between "
          f"{args.first:,} and {args.last:,} episodes; plain loop: {args.plain_episodes} episodes of IQL without "
          f"masks in plain Python, on the row's world; {args.repeats} rounds a row (the plain loop "
          f"{args.plain_runs} times a round), the three taking turns. Each figure: the best [the least-the most "
          "of the rounds]; ratios: best / best (median / median); load average at the row's start and end "
          f"(1, 5, 15 minutes). Start: load {load()}")
    print("| world | algorithm | masks | end to end | loop only | plain loop | end to end / plain | loop / plain "
          "| end to end / loop | load |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---|")
    for name, mission in missions.items():
        masks = masks_of[name]
        for mode in ("strict", "none"):
            setup = run.set_up(mission, masks if mode == "strict" else None, mode)
            free = setup.world if mode == "none" else run.set_up(mission, None, "none").world
            for algo in algos:
                before = load()
                e2e, loop, plain = measure_row(setup.world, free, mission, masks if mode == "strict" else None,
                                               algo, args, tmp)
                print(f"| {name} | {algo} | {mode} | {e2e.cell(1e6, 'M', 2)} | {loop.cell(1e6, 'M', 2)} "
                      f"| {plain.cell(1e3, 'k', 0)} | {e2e.best / plain.best:.1f}x ({e2e.median / plain.median:.1f}x) "
                      f"| {loop.best / plain.best:.1f}x ({loop.median / plain.median:.1f}x) "
                      f"| {e2e.best / loop.best:.2f} | {before} -> {load()} |",
                      flush=True)
    print(f"End: load {load()}")


LEVELS = (("stored", False, None), ("1", True, 1), ("2", True, 2), ("3", True, 3), ("6 (default)", True, None))


def levels_table(missions: dict[str, str], masks_of: dict[str, str], algos, episodes: int) -> None:
    """The final tables' file of one seed of `episodes` episodes per row, stored and at zlib's levels: CPU seconds to
    build it (the least of 3) and its size; every array read back must be the default level's."""
    import io

    from amarlc.output import npz_bytes

    print(f"The final tables' file (tables/seed-0.npz, {episodes:,} episodes: tables, metrics, seed): CPU seconds to "
          f"build it, the least of 3, and MB. Start: load {load()}")
    print("| world | algorithm | masks | " + " | ".join(name for name, _, _ in LEVELS) + " |")
    print("|---|---|---|" + "---:|" * len(LEVELS))
    for name, mission in missions.items():
        for mode in ("strict", "none"):
            w = run.set_up(mission, masks_of[name] if mode == "strict" else None, mode).world
            for algo in algos:
                t = Tables(algo, width_of(w, algo))
                m = np.zeros((episodes, len(metric_columns(w))))
                run_chunk(loop_inputs(w, algo, TrainConfig(episodes=episodes)), t, 0, 0, episodes, True, m)
                arrays = {**t.arrays(), "metrics": m, "seed": np.array(0)}
                reference = npz_bytes(arrays)
                cells = []
                for _, compress, level in LEVELS:
                    best = float("inf")
                    for _ in range(3):
                        c0 = time.process_time()
                        data = npz_bytes(arrays, compress, level)
                        best = min(best, time.process_time() - c0)
                    with np.load(io.BytesIO(data)) as z, np.load(io.BytesIO(reference)) as r:
                        assert sorted(z.files) == sorted(r.files)
                        assert all(z[k].dtype == r[k].dtype and np.array_equal(z[k], r[k]) for k in r.files)
                    cells.append(f"{best:.3f} s, {len(data) / 1e6:.1f} MB")
                print(f"| {name} | {algo} | {mode} | " + " | ".join(cells) + " |", flush=True)
    print(f"End: load {load()}")


if __name__ == "__main__":
    main()
