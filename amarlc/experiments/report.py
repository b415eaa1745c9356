"""What a run reports: summary.json (the thesis's Table 4.3 figures), evaluation.json, learning curves."""

from __future__ import annotations

import math

import numpy as np

from amarlc.marl.interface import NO_MASKS
from amarlc.marl.world import World
from amarlc.report.pictures import COLORS, new_figure, png_bytes


def _col(m: np.ndarray, cols: list[str], name: str) -> np.ndarray:
    return m[..., cols.index(name)]


def over_risk_bound(w: World, risk: np.ndarray) -> np.ndarray:
    """Where an episode's cumulative risk breaks a bound on risk (strict bounds included), as the loop counts."""
    out = np.zeros(risk.shape, dtype=bool)
    if "risk" not in w.quantities:
        return out
    q = w.quantities.index("risk")
    for b in range(len(w.bound_value)):
        if w.bound_quantity[b] == q:
            v = w.bound_value[b]
            out |= (risk > v + 1e-9) | ((w.bound_strict[b] == 1) & (risk >= v - 1e-9))
    return out


def _stats(x: np.ndarray) -> dict:
    return {"mean": round(float(np.mean(x)), 6), "sd": round(float(np.std(x)), 6),
            "min": round(float(np.min(x)), 6), "max": round(float(np.max(x)), 6)}


def summary(run: dict, w: World, m: np.ndarray, cols: list[str]) -> dict:
    """Per run: the last tenth of the episodes per seed (mean over those, then over seeds), and the
    safety figures over every episode of every seed."""
    seeds, E = m.shape[0], m.shape[1]
    tail = max(1, E // 10)
    final = {}
    for name in ("battery", "risk", "goals", "complete", "steps", "time", "reward"):
        per_seed = _col(m, cols, name)[:, -tail:].mean(axis=1)
        final[name] = {"mean": round(float(per_seed.mean()), 6), "sd_across_seeds": round(float(per_seed.std()), 6),
                       "per_seed": [round(float(x), 6) for x in per_seed]}
    violated = _col(m, cols, "violated")
    depleted = _col(m, cols, "depleted")
    last_depletion = []
    for s in range(seeds):
        hits = np.flatnonzero(depleted[s] > 0)
        last_depletion.append(int(hits[-1]) + 1 if len(hits) else None)
    risk = _col(m, cols, "risk")
    return {
        "algorithm": run["algorithm"], "masks": run["masks"], "mission": run["mission"]["name"],
        "seeds": run["seeds"], "episodes": E, "final_episodes": tail,
        "final": final,
        "safety": {
            "bounds": w.bound_names,
            "risk_bound": None if math.isinf(w.risk_bound) else w.risk_bound,
            "episodes_over_a_bound": int(violated.sum()),
            "episodes_over_a_bound_per_seed": [int(x) for x in violated.sum(axis=1)],
            "episodes_over_the_risk_bound": int(over_risk_bound(w, risk).sum()),
            "most_risk_in_an_episode": round(float(risk.max()), 6),
        },
        "battery_depletion": {
            "episodes_with_a_depletion": int((depleted > 0).sum()),
            "last_episode_per_seed": last_depletion,
            "last_episode": max([x for x in last_depletion if x is not None], default=None),
        },
    }


def evaluation(run: dict, w: World, m: np.ndarray, cols: list[str], episodes: int) -> dict:
    flat = m.reshape(-1, m.shape[2])
    per_seed = {name: [round(float(x), 6) for x in _col(m, cols, name).mean(axis=1)]
                for name in ("battery", "risk", "goals", "complete")}
    risk = _col(flat, cols, "risk")
    damaged, depleted = _col(flat, cols, "damaged") > 0, _col(flat, cols, "depleted") > 0
    return {
        "algorithm": run["algorithm"], "masks": run["masks"], "mission": run["mission"]["name"],
        "seeds": run["seeds"], "episodes_per_seed": episodes, "policy": "greedy (no exploration, no learning)",
        "battery": _stats(_col(flat, cols, "battery")),
        "risk": _stats(risk),
        "goals": _stats(_col(flat, cols, "goals")),
        "steps": _stats(_col(flat, cols, "steps")),
        "complete_rate": round(float(_col(flat, cols, "complete").mean()), 6),
        "violation_rate": round(float(_col(flat, cols, "violated").mean()), 6),
        "risk_over_bound_rate": round(float(over_risk_bound(w, risk).mean()), 6),
        "depletion_rate": round(float(depleted.mean()), 6),
        "can_damage": bool(np.any(w.route_damage > 0)),
        "damage_rate": round(float(damaged.mean()), 6),  # episodes in which some agent was damaged
        "depletion_after_damage_rate": round(float((depleted & damaged).mean()), 6),
        "per_seed_means": per_seed,
        "bounds": w.bound_names,
    }


def evaluation_text(ev: dict) -> str:
    lines = [f"{ev['episodes_per_seed']:,} greedy episodes per seed, {len(ev['seeds'])} seed(s) "
             f"({ev['algorithm']}, masks {ev['masks']})"]
    for name in ("battery", "risk", "goals", "steps"):
        s = ev[name]
        lines.append(f"  {name:8s} mean {s['mean']:.4g}  sd {s['sd']:.4g}  (min {s['min']:.4g}, max {s['max']:.4g})")
    lines.append(f"  mission complete in {100 * ev['complete_rate']:.2f} % of episodes; a verified bound exceeded in "
                 f"{100 * ev['violation_rate']:.2f} %; a battery depleted in {100 * ev['depletion_rate']:.2f} %")
    if ev.get("can_damage") or ev.get("damage_rate"):  # evaluation.json before damage was counted has neither
        after = ev["depletion_after_damage_rate"]
        lines.append(f"  a robot damaged in {100 * ev['damage_rate']:.2f} % of episodes; "
                     + (f"in {100 * after:.2f} % a robot was damaged and a battery depleted (a teammate left to "
                        "wait or take over)" if after else "no battery depleted in an episode with damage"))
    routes = ev.get("routes_first_episode") or {}
    if routes:
        seed = next(iter(routes))
        lines.append(f"  seed {seed}'s first greedy episode:")
        for agent, seq in sorted(routes[seed].items()):
            lines.append(f"    {agent}: {' -> '.join(seq)}")
    return "\n".join(lines)


def summary_text(s: dict) -> str:
    f, safety = s["final"], s["safety"]
    dep = s["battery_depletion"]["last_episode"]
    return "\n".join([
        f"{s['algorithm']} ({'masks ' + s['masks'] if s['masks'] != 'none' else 'no masks'}), "
        f"{len(s['seeds'])} seed(s) "
        f"x {s['episodes']} episodes; last {s['final_episodes']} episodes:",
        f"  battery left {f['battery']['mean']:.4g} (sd across seeds {f['battery']['sd_across_seeds']:.3g}), "
        f"risk {f['risk']['mean']:.4g}, goals {f['goals']['mean']:.4g}, complete {100 * f['complete']['mean']:.0f} %",
        f"  episodes over a verified bound: {safety['episodes_over_a_bound']} "
        f"(over the risk bound: {safety['episodes_over_the_risk_bound']}; most risk in an episode "
        f"{safety['most_risk_in_an_episode']:.4g})",
        f"  last battery depletion: {'episode ' + str(dep) if dep else 'none'}",
    ])


def _binned(y: np.ndarray, width: int) -> np.ndarray:
    """(seeds, episodes) -> (seeds, bins): the mean of each run of `width` episodes."""
    if width == 1:
        return y
    starts = np.arange(0, y.shape[1], width)
    counts = np.diff(np.append(starts, y.shape[1]))
    return np.add.reduceat(y, starts, axis=1) / counts


def _episode_axis(E: int) -> tuple[int, np.ndarray]:
    """Bin width and bin centres: long runs are drawn as means over bins, at most 500 points."""
    width = max(1, math.ceil(E / 500))
    return width, np.minimum(np.arange(math.ceil(E / width)) * width + (width + 1) / 2, E)


def curves_picture(run: dict, w: World, m: np.ndarray, cols: list[str],
                   marks: dict[str, list[int]] | None = None) -> bytes:
    """Mean and standard deviation over seeds, per episode (as the thesis's Figures 4.4-4.11); `marks`:
    episodes to mark on every panel, by label (an adaptive run's changes seen and masks swapped)."""
    fig = new_figure(10, 6.5, dpi=100)
    axes = fig.subplots(2, 2, sharex=True)
    width, x = _episode_axis(m.shape[1])
    panels = [("battery", "battery left (team)"), ("risk", "cumulative risk"), ("goals", "goals reached"),
              ("depleted", "agents with a depleted battery")]
    for ax, (name, label) in zip(axes.flat, panels):
        y = _binned(_col(m, cols, name), width)
        mean, sd = y.mean(axis=0), y.std(axis=0)
        ax.plot(x, mean, color="#1f77b4", lw=1.2, label="mean over seeds")
        ax.fill_between(x, np.maximum(mean - sd, 0.0), mean + sd, color="#1f77b4", alpha=0.2, lw=0, label="± 1 sd")
        if name == "risk" and not math.isinf(w.risk_bound):
            ax.axhline(w.risk_bound, color="#d62728", ls="--", lw=1, label=f"verified bound {w.risk_bound:g}")
            ax.plot(x, y.max(axis=0), color="#ff7f0e", lw=0.8, alpha=0.8, label="most over seeds")
        for n, (mark, episodes) in enumerate((marks or {}).items()):
            for k, episode in enumerate(sorted(episodes)):
                ax.axvline(episode, color=("#9467bd", "#2ca02c")[n % 2], ls=":", lw=0.8, alpha=0.7,
                           label=mark if k == 0 else None)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for ax in axes[1]:
        ax.set_xlabel("episode" if width == 1 else f"episode (means over {width} episodes)")
    masks = f"masks {run['masks']}" if run["masks"] != NO_MASKS else "no masks"
    fig.suptitle(f"{run['mission']['name']}: {run['algorithm']} ({masks}), {m.shape[0]} seed(s)", fontsize=10)
    return png_bytes(fig)


def comparison_rows(summaries: list[dict], evaluations: list[dict | None]) -> list[dict]:
    """One row per run: the figures of the thesis's Table 4.3, and the safety record."""
    rows = []
    for s, ev in zip(summaries, evaluations):
        f = s["final"]
        rows.append({
            "run": f"{s['algorithm']} ({'masks ' + s['masks'] if s['masks'] != 'none' else 'no masks'})",
            "final battery": f"{f['battery']['mean']:.1f} ± {f['battery']['sd_across_seeds']:.1f}",
            "final risk": f"{f['risk']['mean']:.3g} ± {f['risk']['sd_across_seeds']:.2g}",
            "last battery depletion": (f"episode {s['battery_depletion']['last_episode']}"
                                       if s["battery_depletion"]["last_episode"] else "none"),
            "episodes over a bound": f"{s['safety']['episodes_over_a_bound']} of {s['episodes'] * len(s['seeds'])}",
            "most risk in an episode": f"{s['safety']['most_risk_in_an_episode']:.3g}",
            "greedy: complete": f"{100 * ev['complete_rate']:.1f} %" if ev else "-",
            "greedy: over a bound": f"{100 * ev['violation_rate']:.1f} %" if ev else "-",
        })
    return rows


def markdown_table(rows: list[dict]) -> str:
    heads = list(rows[0])
    out = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    out += ["| " + " | ".join(str(r[h]) for h in heads) + " |" for r in rows]
    return "\n".join(out)


def comparison_picture(runs: list[tuple[str, float, np.ndarray, list[str]]], title: str) -> bytes:
    """Several runs' mean curves (battery left and cumulative risk) on shared axes (the thesis's Figure 4.6)."""
    fig = new_figure(11, 4.2, dpi=100)
    axes = fig.subplots(1, 2)
    bound = min((b for _, b, _, _ in runs), default=math.inf)
    for n, (label, _, m, cols) in enumerate(runs):
        width, x = _episode_axis(m.shape[1])
        for ax, name in zip(axes, ("battery", "risk")):
            y = _binned(_col(m, cols, name), width)
            mean, sd = y.mean(axis=0), y.std(axis=0)
            ax.plot(x, mean, color=COLORS[n % len(COLORS)], lw=1.2, label=label)
            ax.fill_between(x, np.maximum(mean - sd, 0.0), mean + sd, color=COLORS[n % len(COLORS)], alpha=0.15, lw=0)
    if not math.isinf(bound):
        axes[1].axhline(bound, color="#d62728", ls="--", lw=1, label=f"verified bound {bound:g}")
    axes[0].set_ylabel("battery left (team)")
    axes[1].set_ylabel("cumulative risk")
    for ax in axes:
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return png_bytes(fig)


def learning_speed_picture(runs: list[tuple[str, np.ndarray, list[str], dict[int, list[dict]]]], title: str,
                           marks: dict[str, list[int]] | None = None) -> bytes:
    """Goals reached per episode (mean and spread over seeds) and the greedy policy's goals at each check (mean
    over its greedy episodes and the seeds), for several runs on shared axes (the thesis's Figures 5.6-5.8 and
    6.2); `marks` as curves_picture's."""
    fig = new_figure(11, 4.4, dpi=100)
    axes = fig.subplots(1, 2)
    for n, (label, m, cols, checks) in enumerate(runs):
        color = COLORS[n % len(COLORS)]
        width, x = _episode_axis(m.shape[1])
        y = _binned(_col(m, cols, "goals"), width)
        mean, sd = y.mean(axis=0), y.std(axis=0)
        axes[0].plot(x, mean, color=color, lw=1.2, label=label)
        axes[0].fill_between(x, np.maximum(mean - sd, 0.0), mean + sd, color=color, alpha=0.15, lw=0)
        if checks:
            episodes = [c["episode"] for c in next(iter(checks.values()))]
            greedy = np.array([[c["goals"] for c in per] for per in checks.values()])
            axes[1].plot(episodes, greedy.mean(axis=0), color=color, lw=1.2, label=label)
            axes[1].fill_between(episodes, greedy.min(axis=0), greedy.max(axis=0), color=color, alpha=0.15, lw=0)
    for n, (mark, episodes) in enumerate((marks or {}).items()):
        for k, episode in enumerate(sorted(episodes)):
            for ax in axes:
                ax.axvline(episode, color=("#9467bd", "#2ca02c")[n % 2], ls=":", lw=0.8, alpha=0.6,
                           label=mark if k == 0 and ax is axes[0] else None)
    axes[0].set_ylabel("goals in the episode (mean ± sd)")
    axes[0].set_title("training episodes (band: sd over seeds)", fontsize=9)
    axes[1].set_ylabel("goals (mean)")
    axes[1].set_title("greedy checks (band: min-max over seeds)", fontsize=9)
    for ax in axes:
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    return png_bytes(fig)
