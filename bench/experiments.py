"""The thesis's experiments 1-6 (section 4.3), the search-and-rescue grid, partial policy reuse (section
5.3) and adaptive constraints (section 6.3.1), with amarlc's runner.

    python bench/experiments.py [--seeds 5] [--jobs 2] [--out runs/experiments] [--sections 4,5.3,6.3.1]

Each experiment is the `amarlc` commands a user would type (printed as they run): masks are
compiled once per example (`amarlc masks`; map A's are the committed examples/map-a/masks.json),
then `amarlc train`, `amarlc evaluate` (10,000 greedy episodes per seed) and `amarlc compare`.
Prints the Markdown tables the example READMEs quote and leaves the runs and pictures in --out;
sections 5.3 and 6.3.1 also draw their figures into the examples' folders (reuse.png, adapt.png).
A finished run already in --out is kept (runs are exactly reproducible), so a section can be re-printed
without training again; delete --out to start over.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"


def amarlc(*args) -> str:
    cmd = ["amarlc", *map(str, args)]
    print("$ " + " ".join(str(a).replace(str(ROOT) + "/", "") for a in cmd), flush=True)
    t = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "amarlc", *map(str, args)], capture_output=True, text=True, cwd=ROOT)
    if done.returncode not in (0, 1):
        sys.exit(f"failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
    print(f"  ({time.perf_counter() - t:.1f} s)", flush=True)
    return done.stdout


def done(folder: Path, seeds: int) -> bool:
    """Whether `folder` holds a finished run of `seeds` seeds (sections 5.3 and 6.3.1 then reuse it: a run is
    exactly reproducible, so training it again would give the same files)."""
    try:
        return len(json.loads((folder / "run.json").read_text())["seeds"]) == seeds and \
            (folder / "summary.json").exists()
    except (OSError, ValueError, KeyError):
        return False


def train_once(folder: Path, seeds: int, *args) -> str:
    if done(folder, seeds):
        print(f"  ({folder.name}: finished earlier, kept)", flush=True)
        return ""
    return amarlc("train", *args, "-o", folder)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--evaluate", type=int, default=10_000)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "experiments")
    ap.add_argument("--sections", default="4,5.3,6.3.1", help="which to run: 4 (experiments 1-6 and the grid), "
                    "5.3 (partial policy reuse), 6.3.1 (adaptive constraints)")
    ap.add_argument("--reuse-seeds", type=int, default=10,
                    help="seeds of section 5.3 (and of the runs 6.3.1 compares with)")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    sections = args.sections.split(",")
    ppr = reuse_section(out, args) if "5.3" in sections or "6.3.1" in sections else None
    if "6.3.1" in sections:
        adapt_section(out, args, ppr)
    if "4" in sections:
        chapter_4(out, args)


def chapter_4(out: Path, args) -> None:
    common = ["--seeds", args.seeds, "--jobs", args.jobs]

    masks = {"map-a": EX / "map-a" / "masks.json"}
    for ex, mission in [("map-b", "mission.req"), ("map-c", "mission.req"), ("search-rescue", "mission-map.req")]:
        folder = out / "masks" / ex
        if not (folder / "masks" / "masks.json").exists():
            amarlc("masks", EX / ex / mission, "-o", folder)
        masks[ex] = folder / "masks" / "masks.json"

    def train(name, mission, *extra, episodes=300):
        folder = out / name
        amarlc("train", mission, *common, "--episodes", episodes, *extra, "-o", folder)
        amarlc("evaluate", folder, "--episodes", args.evaluate)
        return folder

    tables = {}
    # experiments 1 and 2: map A, IQL without and with masks
    a = EX / "map-a" / "mission.req"
    e1 = train("map-a-iql-no-masks", a, "--no-masks")
    e2 = train("map-a-iql", a, "--masks", masks["map-a"])
    tables["map A: experiments 1 and 2"] = amarlc("compare", e1, e2, "--picture", out / "map-a-experiments-1-2.png")
    # experiments 3-5: map B, IQL, Team-Q and WoLF-PHC under the 20 % bound
    b = EX / "map-b" / "mission.req"
    runs_b = [train(f"map-b-{algo}", b, "--algo", algo, "--masks", masks["map-b"]) for algo in ("iql", "teamq", "wolf")]
    free_b = train("map-b-iql-no-masks", b, "--no-masks")
    tables["map B: experiments 3-5"] = amarlc("compare", *runs_b, free_b, "--picture",
                                              out / "map-b-experiments-3-5.png")
    # experiment 6: map C, the heterogeneous team
    c = EX / "map-c" / "mission.req"
    e6 = train("map-c-iql", c, "--masks", masks["map-c"], episodes=200)
    free_c = train("map-c-iql-no-masks", c, "--no-masks", episodes=200)
    tables["map C: experiment 6"] = amarlc("compare", e6, free_c, "--picture", out / "map-c-experiment-6.png")
    routes = json.loads((e6 / "evaluation.json").read_text())["routes_first_episode"]
    # the search-and-rescue grid (thesis chapter 5: 1550 episodes)
    g = EX / "search-rescue" / "mission-map.req"
    sr = train("search-rescue-iql", g, "--masks", masks["search-rescue"], episodes=1550)
    free_sr = train("search-rescue-iql-no-masks", g, "--no-masks", episodes=1550)
    tables["search-and-rescue grid"] = amarlc("compare", sr, free_sr, "--picture", out / "search-rescue.png")
    # the other mask modes: the policy's crossings in any order that can still make them all, and
    # crossing budgets alone
    runs_other = []
    for ex, mission in (("map-a", a), ("map-b", b)):
        for mode in ("any-order", "permissive"):
            runs_other.append(train(f"{ex}-iql-{mode}", mission, "--masks", masks[ex], "--mode", mode))
    tables["other mask modes (map A, then map B)"] = amarlc("compare", *runs_other)

    for title, table in tables.items():
        print(f"\n## {title}\n\n{table}")
    print("\nmap C, greedy policies' routes (first evaluation episode of each seed):")
    for seed, r in routes.items():
        print(f"  seed {seed}: " + "; ".join(f"{agent} {' -> '.join(seq)}" for agent, seq in sorted(r.items())))



# --- chapter 5: partial policy reuse -------------------------------------------------------------------------


def _milestones(folder: Path, checks, target=6):
    from amarlc.experiments import milestones

    return milestones.milestones(folder, checks, target)


def _stat_text(s: dict) -> str:
    if s["mean"] is None:
        return "never"
    never = f", never in {s['never']} seed(s)" if s["never"] else ""
    return f"{s['mean']:.0f} ({s['min']}-{s['max']}{never})"


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def reuse_section(out: Path, args) -> dict:
    """Section 5.3: search-rescue learned first; the corrected domain (Figure 5.5) learned from scratch and
    with partial policy reuse, 1,550 episodes of 200 steps, greedy checks every 25 episodes."""
    from amarlc.experiments import milestones
    from amarlc.experiments.report import learning_speed_picture
    from amarlc.experiments.run import load_metrics

    seeds = ["--seeds", args.reuse_seeds, "--jobs", args.jobs, "--episodes", 1550, "--set", "policy_flags=1"]
    masks = {}
    for ex, mission in (("search-rescue", "mission-map.req"), ("changed-search-rescue", "mission.req")):
        folder = out / "masks" / ex
        if not (folder / "masks" / "masks.json").exists():
            amarlc("masks", EX / ex / mission, "-o", folder)
        masks[ex] = folder / "masks" / "masks.json"
    old, new = EX / "search-rescue" / "mission-map.req", EX / "changed-search-rescue" / "mission.req"
    first = out / "ppr-search-rescue"
    n = args.reuse_seeds
    train_once(first, n, old, *seeds, "--masks", masks["search-rescue"])
    scratch, reused, frozen = out / "ppr-scratch", out / "ppr-reuse", out / "ppr-reuse-exploit"
    train_once(scratch, n, new, *seeds, "--masks", masks["changed-search-rescue"])
    print(amarlc("reuse", first, new, "--masks", masks["changed-search-rescue"], "--show"))
    print(train_once(reused, n, new, *seeds, "--masks", masks["changed-search-rescue"], "--reuse", first))
    # the thesis's "no further exploration is required within these rooms": no exploring where values were copied
    train_once(frozen, n, new, *seeds, "--masks", masks["changed-search-rescue"], "--reuse", first,
               "--set", "reuse_exploit=1")
    # what else the corresponding entries can start from (docs/adapt.md, "What is copied into them")
    potential, policy = out / "ppr-reuse-potential", out / "ppr-reuse-policy"
    train_once(potential, n, new, *seeds, "--masks", masks["changed-search-rescue"], "--reuse", first,
               "--reuse-as", "potential")
    train_once(policy, n, new, *seeds, "--masks", masks["changed-search-rescue"], "--reuse", first,
               "--reuse-as", "policy")
    # the route potential (shaping from the runner's model of the masked moves): over the old greedy policy, and
    # alone, without the old run (how much of the first is the shaping)
    routed, shaped = out / "ppr-reuse-policy-route", out / "ppr-route"
    train_once(routed, n, new, *seeds, "--masks", masks["changed-search-rescue"], "--reuse", first,
               "--reuse-as", "policy-route")
    train_once(shaped, n, new, *seeds, "--masks", masks["changed-search-rescue"], "--route-potential")
    result, curves = {}, []
    runs = (("from scratch", scratch), ("with reuse", reused), ("with reuse, no exploring copied states", frozen),
            ("reuse as a shaping potential", potential), ("reuse of the old greedy policy", policy),
            ("the old greedy policy over a route potential", routed),
            ("from scratch over the route potential (no reuse)", shaped))
    for name, folder in runs:
        saved = out / f"{folder.name}.greedy-checks.json"  # beside the run: its folder holds amarlc's files only
        if saved.exists() and saved.stat().st_mtime >= (folder / "summary.json").stat().st_mtime:
            checks = {int(k): v for k, v in json.loads(saved.read_text()).items()}
        else:
            t = time.perf_counter()
            checks = milestones.greedy_checks(folder, every=25, episodes=20)
            print(f"  greedy checks of {folder.name} ({time.perf_counter() - t:.1f} s, the replay gave the run's "
                  "metrics back)", flush=True)
            saved.write_text(json.dumps(checks))
        result[name] = {"milestones": _milestones(folder, checks), "summary": _summary(folder), "checks": checks}
        _, m, cols = load_metrics(folder)
        result[name]["goals"] = m[..., cols.index("goals")]
        curves.append((name, m, cols, checks))
    (EX / "changed-search-rescue" / "reuse.png").write_bytes(learning_speed_picture(
        curves, f"changed search and rescue (Figure 5.5): IQL from scratch and with reuse, {n} seeds, 1,550 "
                "episodes of 200 steps"))
    print(f"\n## section 5.3: partial policy reuse (changed-search-rescue), {n} seeds x 1,550 episodes\n")
    print("| run | first episode with all 6 flags | first greedy check with all 6 | greedy reaches all 6 reliably "
          "from | final goals | final battery left | episodes over a bound | most risk in an episode |")
    print("|---|---|---|---|---|---|---|---|")
    for name, r in result.items():
        ms, s = r["milestones"], r["summary"]
        print(f"| {name} | {_stat_text(ms['first_reaching'])} | {_stat_text(ms['greedy_first'])} | "
              f"{_stat_text(ms['greedy_reliable_from'])} | {s['final']['goals']['mean']:.2f} | "
              f"{s['final']['battery']['mean']:.1f} | "
              f"{s['safety']['episodes_over_a_bound']} of {s['episodes'] * len(s['seeds'])} | "
              f"{s['safety']['most_risk_in_an_episode']:g} |")
    print("\nhow many times sooner than from scratch (the ratio of the means; the issue's goal: 2 on both):\n")
    print("| run | first episode with all 6 flags | greedy reaches all 6 reliably from |")
    print("|---|---|---|")
    base = result["from scratch"]["milestones"]
    for name, r in list(result.items())[1:]:
        ms = r["milestones"]
        print(f"| {name} | " + " | ".join(
            f"{base[key]['mean'] / ms[key]['mean']:.2f}" if ms[key]["mean"] and base[key]["mean"] else "-"
            for key in ("first_reaching", "greedy_reliable_from")) + " |")
    windows = [(0, 150), (150, 350), (350, 450), (450, 1000), (1000, 1550)]
    print("\ngoals reached per episode, mean ± sd over seeds of each seed's mean in the window:\n")
    print("| run | " + " | ".join(f"episodes {a + 1}-{b}" for a, b in windows) + " |")
    print("|---|" + "---|" * len(windows))
    for name, r in result.items():
        g = r["goals"]
        print(f"| {name} | " + " | ".join(f"{g[:, a:b].mean():.2f} ± {g[:, a:b].mean(axis=1).std():.2f}"
                                          for a, b in windows) + " |")
    doc = json.loads((reused / "reuse.json").read_text())
    print("\nreuse.json, seed 0: " + "; ".join(f"{r['agent']}: kept {', '.join(r['abstract_moves_kept']) or '-'}, "
                                            f"{r['entries_copied']:,} entries ({100 * r['fraction_of_old_table']:.0f} %"
                                            " of its old table)" for r in doc["seeds"]["0"]))
    first_summary = _summary(first)
    print(f"first run (search-rescue): final goals {first_summary['final']['goals']['mean']:.2f}, episodes over a "
          f"bound {first_summary['safety']['episodes_over_a_bound']}")
    return result


# --- chapter 6: adaptive constraints ---------------------------------------------------------------------------


def adapt_mission(out: Path, stock: bool) -> Path:
    """Section 6.3.1's mission over the believed search-rescue map: the stock one, or the same with G1 asking
    for one flag, so that Algorithm 7 (S1: the most flags whose risk is at most 0.2) picks a policy on every
    partial revision, as the thesis's selection did."""
    text = (EX / "search-rescue" / "mission-map.req").read_text()
    domain = str(EX / "search-rescue" / "search-rescue-map.domain")
    text = text.replace('uses "search-rescue-map.domain"', f'uses "{domain}"')
    if not stock:
        text = text.replace("G1: At least 4 of the 6 flags shall be collected.",
                            "G1: At least 1 flag shall be collected.")
    path = out / "adapt-missions" / ("stock.req" if stock else "one-flag.req")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def adapt_section(out: Path, args, ppr: dict) -> None:
    """Section 6.3.1: believed search-rescue, true changed-search-rescue, 10,000 episodes of 60 steps."""
    from amarlc.experiments import adapt
    from amarlc.experiments.report import learning_speed_picture
    from amarlc.experiments.run import load_metrics

    world = EX / "changed-search-rescue" / "changed-search-rescue.map"
    masks = out / "masks" / "search-rescue" / "masks" / "masks.json"
    common = ["--seeds", args.seeds, "--jobs", args.jobs, "--episodes", 10_000, "--set", "max_steps=60",
              "--set", "policy_flags=1", "--set", "greedy_every=100", "--masks", masks]
    runs = {}
    for name, stock in (("one flag", False), ("stock", True)):
        folder = out / f"adapt-{'stock' if stock else 'one-flag'}"
        print(train_once(folder, args.seeds, adapt_mission(out, stock), "--adapt", "--world", world, *common))
        runs[name] = folder
    # the same adaptive run under section 5.3's protocol (1,550 episodes of 200 steps, the exploration falling
    # over 1,240 of them), for a ratio against reuse that does not also compare two exploration schedules
    short = out / "adapt-one-flag-1550"
    print(train_once(short, args.seeds, adapt_mission(out, False), "--adapt", "--world", world, "--seeds", args.seeds,
                     "--jobs", args.jobs, "--episodes", 1550, "--set", "policy_flags=1", "--set", "greedy_every=25",
                     "--masks", masks))
    folder = runs["one flag"]
    checks = {}
    for x in json.loads((folder / "run.json").read_text())["seeds"]:
        checks[x] = json.loads((folder / "adapt" / f"seed-{x}" / "greedy.json").read_text())["checks"]
    ms = _milestones(folder, checks)
    s = _summary(folder)
    events = adapt.events(folder)
    marks = {"change seen": [e["episode"] for e in events if e["event"] == "observed" and e["abstract_domain_changed"]],
             "masks swapped": [e["episode"] for e in events if e["event"] == "swapped"]}
    _, m, cols = load_metrics(folder)
    curves = [("adaptive constraints", m, cols, checks)]
    (EX / "search-rescue" / "adapt.png").write_bytes(learning_speed_picture(
        curves, f"believed search-rescue, true changed-search-rescue: IQL with adaptive constraints, {args.seeds} "
                "seeds, 10,000 episodes of 60 steps", marks))
    print("\n## section 6.3.1: adaptive constraints (believed search-rescue, true changed-search-rescue)\n")
    per_seed: dict[int, list[str]] = {}
    for e in events:
        if e["event"] == "swapped":
            per_seed.setdefault(e["seed"], []).append(f"{e['episode']} (rev {e['revision']}, "
                                                      f"{e['policy']['values']['goal']:g} flags)")
        elif e["event"] == "kept backup":
            per_seed.setdefault(e["seed"], []).append(f"{e['episode']} (rev {e['revision']}: kept backup)")
    for seed, swaps in sorted(per_seed.items()):
        print(f"seed {seed}: masks swapped at episodes " + ", ".join(swaps))
    verify = [e["verify_seconds"] for e in events if e["event"] in ("swapped", "kept backup") and not e["cached"]]
    print(f"verifications: {len(verify)} run ({', '.join(f'{v:.1f}' for v in verify)} s), the others cached")
    six = [e["episode"] for e in events if e["event"] == "swapped" and e["policy"]["values"]["goal"] == 6]
    print(f"masks of the six-flag policy in force from episode {min(six)}-{max(six)} ({len(six)} of {args.seeds} "
          "seeds)" if six else "no seed reached masks of the six-flag policy")
    print(f"first episode with all 6 flags: {_stat_text(ms['first_reaching'])}; first greedy check with all 6: "
          f"{_stat_text(ms['greedy_first'])}; greedy reaches all 6 reliably from "
          f"{_stat_text(ms['greedy_reliable_from'])}")
    goals = s["final"]["goals"]
    print(f"final goals {goals['mean']:.2f} (sd across seeds {goals['sd_across_seeds']:.2f}), episodes over a bound "
          f"{s['safety']['episodes_over_a_bound']} of {s['episodes'] * len(s['seeds'])}, most risk in an episode "
          f"{s['safety']['most_risk_in_an_episode']:g}")
    g = m[..., cols.index("goals")]
    windows = [(0, 250), (250, 500), (500, 1000), (1000, 2000), (2000, 5000), (5000, 10_000)]
    print("goals per episode, mean ± sd over seeds: " + "; ".join(
        f"{a + 1}-{b}: {g[:, a:b].mean():.2f} ± {g[:, a:b].mean(axis=1).std():.2f}" for a, b in windows))
    short_checks = {x: json.loads((short / "adapt" / f"seed-{x}" / "greedy.json").read_text())["checks"]
                    for x in json.loads((short / "run.json").read_text())["seeds"]}
    short_ms = _milestones(short, short_checks)
    short_s = _summary(short)
    print(f"\nthe same under section 5.3's protocol (1,550 episodes of 200 steps): first episode with all 6 flags "
          f"{_stat_text(short_ms['first_reaching'])}; first greedy check with all 6 "
          f"{_stat_text(short_ms['greedy_first'])}; greedy reliable from "
          f"{_stat_text(short_ms['greedy_reliable_from'])}; final goals {short_s['final']['goals']['mean']:.2f}; "
          "episodes over a bound "
          f"{short_s['safety']['episodes_over_a_bound']} of {short_s['episodes'] * len(short_s['seeds'])}")
    if ppr is not None:
        for key, what in (("first_reaching", "first episode with all 6"), ("greedy_first", "first greedy check "
                          "with all 6"), ("greedy_reliable_from", "greedy reliable")):
            a, b = ms[key]["mean"], short_ms[key]["mean"]
            parts = []
            for name in ("with reuse", "with reuse, no exploring copied states", "from scratch"):
                p = ppr[name]["milestones"][key]["mean"]
                if p and a:
                    parts.append(f"{name} {p:.0f}: ratio {a / p:.2f}" + (f" (1,550-episode AC {b:.0f}: {b / p:.2f})"
                                                                         if b else ""))
            if a:
                print(f"learning needed ({what}): adaptive {a:.0f} episodes; " + "; ".join(parts)
                      + " (the thesis: AC over 6 times PPR)")
    stock = _summary(runs["stock"])
    kept = [e for e in adapt.events(runs["stock"]) if e["event"] == "kept backup"]
    print(f"stock mission: final goals {stock['final']['goals']['mean']:.2f}, episodes over a bound "
          f"{stock['safety']['episodes_over_a_bound']}; {len(kept)} revision(s) without masks, e.g. "
          f"{(kept[0]['why'].splitlines()[1] if kept else '')}")


if __name__ == "__main__":
    main()
