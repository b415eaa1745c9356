"""What a run reports: summary.json (the thesis's Table 4.3 figures), evaluation.json, learning curves."""

from __future__ import annotations

import math

import numpy as np

from amarlc.marl.interface import NO_MASKS
from amarlc.marl.world import World
from amarlc.report.canvas import COLORS, new_figure, png_bytes

# summary.json's and evaluation.json's formats: each has a JSON Schema beside this module (summary.schema.json,
# evaluation.schema.json; run.json's is run.schema.json); docs/files.md says what may change within a version
SUMMARY_FORMAT = "amarlc-summary/1"
EVALUATION_FORMAT = "amarlc-evaluation/1"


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
        "format": SUMMARY_FORMAT,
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
        "format": EVALUATION_FORMAT,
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
    return png_bytes(curves_figure(run, w, m, cols, marks))


def curves_figure(run: dict, w: World, m: np.ndarray, cols: list[str], marks: dict[str, list[int]] | None = None):
    """curves_picture's figure: battery, risk, goals and depleted batteries, and on a world whose routes can
    damage a robot the agents damaged, each panel's axis from 0 when its curve is flat."""
    panels = [("battery", "battery left (team)"), ("risk", "cumulative risk"), ("goals", "goals reached"),
              ("depleted", "agents with a depleted battery")]
    if np.any(np.asarray(w.route_damage) > 0):
        panels.append(("damaged", "agents damaged"))
    rows = (len(panels) + 1) // 2
    fig = new_figure(10, 3.25 * rows, dpi=100)
    axes = fig.subplots(rows, 2, sharex=True)
    width, x = _episode_axis(m.shape[1])
    for ax, (name, label) in zip(axes.flat, panels):
        y = _binned(_col(m, cols, name), width)
        mean, sd = y.mean(axis=0), y.std(axis=0)
        ax.plot(x, mean, color="#1f77b4", lw=1.2, label="mean over seeds")
        ax.fill_between(x, np.maximum(mean - sd, 0.0), mean + sd, color="#1f77b4", alpha=0.2, lw=0, label="± 1 sd")
        shown = [mean + sd]
        if name == "risk" and not math.isinf(w.risk_bound):
            ax.axhline(w.risk_bound, color="#d62728", ls="--", lw=1, label=f"verified bound {w.risk_bound:g}")
            ax.plot(x, y.max(axis=0), color="#ff7f0e", lw=0.8, alpha=0.8, label="most over seeds")
            shown += [np.array([w.risk_bound]), y.max(axis=0)]
        for n, (mark, episodes) in enumerate((marks or {}).items()):
            for k, episode in enumerate(sorted(episodes)):
                ax.axvline(episode, color=("#9467bd", "#2ca02c")[n % 2], ls=":", lw=0.8, alpha=0.7,
                           label=mark if k == 0 else None)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        plain_axis(ax, np.concatenate([mean - sd, *shown]))
    for ax in list(axes.flat)[len(panels):]:
        ax.set_axis_off()
    for ax in axes[-1]:
        ax.set_xlabel("episode" if width == 1 else f"episode (means over {width} episodes)")
    if len(panels) % 2:
        axes[-2][1].xaxis.set_tick_params(labelbottom=True)
        axes[-2][1].set_xlabel(axes[-1][0].get_xlabel())
    masks = f"masks {run['masks']}" if run["masks"] != NO_MASKS else "no masks"
    fig.suptitle(f"{run['mission']['name']}: {run['algorithm']} ({masks}), {m.shape[0]} seed(s)", fontsize=10)
    return fig


def plain_axis(ax, values: np.ndarray) -> None:
    """Plain numbers on the y axis (no offset such as '1e-17 + 3'), and a flat curve of values that are never
    negative on an axis from 0 (matplotlib would centre it on a range reaching below 0)."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0 or values.min() < -1e-12:
        return
    low, high = float(values.min()), float(values.max())
    if high - low <= 1e-9 * max(1.0, abs(high)):
        ax.set_ylim(0.0, high * 1.25 if high > 0 else 1.0)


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


ALGORITHM_COLOURS = {"iql": "#1f77b4", "teamq": "#ff7f0e", "wolf": "#2ca02c"}
MODE_STYLES = {"strict": "-", "any-order": "-.", "permissive": "--", NO_MASKS: ":"}
SHADES = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
          "#d62728")
MARKERS = ("", "o", "s", "^", "v", "D", "x", "+", "*", "P")


def run_styles(runs: list[tuple[str, str]]) -> list[dict]:
    """A line style per run that no other run shares: the colour says the algorithm, the dash the mask mode
    (strict solid, any-order dash-dot, permissive dashed, no masks dotted), a marker the runs that share both
    (hyperparameters, missions)."""
    seen: dict[tuple[str, str], int] = {}
    out = []
    for algorithm, mode in runs:
        k = seen[(algorithm, mode)] = seen.get((algorithm, mode), -1) + 1
        colour = ALGORITHM_COLOURS.get(algorithm, SHADES[len(ALGORITHM_COLOURS) + sum(map(ord, algorithm)) % 4])
        style = {"color": colour, "ls": MODE_STYLES.get(mode, "-"), "marker": MARKERS[k % len(MARKERS)]}
        if k >= len(MARKERS):  # more runs of one algorithm and mode than markers: shades too
            style["color"] = SHADES[(k // len(MARKERS)) % len(SHADES)]
        out.append(style)
    return out


def smoothed(y: np.ndarray, window: int) -> np.ndarray:
    """A centred moving average (the ends over what they have): a curve of noisy episodes read as its trend."""
    if window <= 1 or y.size <= 2:
        return y
    kernel = np.ones(window)
    return np.convolve(y, kernel, "same") / np.convolve(np.ones_like(y), kernel, "same")


def comparison_picture(runs: list[tuple], title: str) -> bytes:
    """Several runs' mean curves (battery left and cumulative risk) on shared axes (the thesis's Figure 4.6)."""
    return png_bytes(comparison_figure(runs, title))


def comparison_figure(runs: list[tuple], title: str):
    """comparison_picture's figure. `runs`: (label, risk bound, metrics, columns, algorithm, mask mode) per run.
    Each run's mean over seeds, smoothed over about a twentieth of its episodes, with its band (± 1 sd over seeds,
    smoothed alike), in a style of its own (run_styles); the legend beside the axes, not over the data."""
    fig = new_figure(12.5, 4.6, dpi=100)
    fig.set_layout_engine("constrained")
    axes = fig.subplots(1, 2)
    bound = min((r[1] for r in runs), default=math.inf)
    styles = run_styles([(r[4], r[5]) if len(r) > 5 else (r[0], "") for r in runs])
    handles = []
    lows: dict[str, list] = {"battery": [], "risk": []}
    for (label, _, m, cols, *_), style in zip(runs, styles):
        width, x = _episode_axis(m.shape[1])
        window = max(1, round(len(x) / 20))
        for ax, name in zip(axes, ("battery", "risk")):
            y = _binned(_col(m, cols, name), width)
            mean, sd = smoothed(y.mean(axis=0), window), smoothed(y.std(axis=0), window)
            line, = ax.plot(x, mean, color=style["color"], ls=style["ls"], marker=style["marker"] or None,
                            markevery=max(1, len(x) // 8), markersize=4, lw=1.4, label=label)
            ax.fill_between(x, np.maximum(mean - sd, 0.0), mean + sd, color=style["color"], alpha=0.12, lw=0)
            lows[name] += [mean - sd, mean + sd]
            if name == "battery":
                handles.append(line)
    if not math.isinf(bound):
        handles.append(axes[1].axhline(bound, color="#d62728", ls="--", lw=1, label=f"verified bound {bound:g}"))
        lows["risk"].append(np.array([bound]))
    axes[0].set_ylabel("battery left (team)")
    axes[1].set_ylabel("cumulative risk")
    for ax, name in zip(axes, ("battery", "risk")):
        ax.set_xlabel("episode (smoothed mean over seeds; band: ± 1 sd)")
        ax.grid(alpha=0.3)
        if lows[name]:
            plain_axis(ax, np.concatenate(lows[name]))
    fig.legend(handles=handles, loc="outside right center", fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=10)
    return fig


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
