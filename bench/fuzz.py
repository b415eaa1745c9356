"""A seeded fuzzing campaign per grammar: inputs, outcomes, and the minimal reproducer of each distinct failure.

    python bench/fuzz.py --grammar mission -n 100000 --seed 1 --jobs 2
    python bench/fuzz.py --grammar all -n 5000 --save fuzz-out     # every grammar; reproducers to fuzz-out/
    python bench/fuzz.py --grammar map -n 2000 --full-share 1      # every input through explain
    python bench/fuzz.py --grammar mission --seed 11 --input 12    # one input: its files, outcome, reproducer
    python bench/fuzz.py --grammar all -n 100000 --seconds 1800    # at most 30 minutes per grammar

Inputs are mutations of the bundled examples and derivations of amarlc's Lark grammars (mission,
domain, map legend and cells, matrix), built from (seed, grammar, index) alone (tests/fuzzing.py).
Most run through the front end; `--full-share` of them through everything `amarlc explain` does in
process (encoder, Storm's parsers, the explanation), and `--cli-share` also through the real command
line. Each input has `--timeout` seconds of CPU time (a hang past it is recorded; CPU time, so that a
loaded machine does not turn slow inputs into hangs) and each worker a memory cap
(`--memory-mb`, a blow-up is a recorded crash). Failures are deduplicated by outcome, exception type
and the innermost amarlc frame, and each distinct one is shrunk to a minimal reproducer; `--save DIR`
writes each as a folder (its files, failure.txt with the traceback, original/ with the input found).
Exit status 1 when there was a crash, a hang or an unlocated error.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fuzzing import FAILURES, KINDS, Campaign, Failure, Pool, Settings, campaign, make_case, run_cases  # noqa: E402


def show(text: str, width: int = 110, most: int = 12) -> list[str]:
    """A file's lines for the terminal: control and odd characters escaped, long lines and files cut."""
    lines = text.split("\n")
    out = []
    for line in lines[:most]:
        shown = "".join(ch if ch.isprintable() or ch == "\t" else repr(ch)[1:-1] for ch in line)
        out.append("      | " + (shown if len(shown) <= width else shown[:width] + f"... ({len(shown)} chars)"))
    if len(lines) > most:
        out.append(f"      | ... ({len(lines)} lines)")
    return out


def failure_lines(k: int, f: Failure) -> list[str]:
    o = f.outcome
    case = f.minimal or f.case
    head = f"  {k}. {o.kind} {o.detail.split(chr(10))[0][:160]}"
    out = [head, f"     at {o.place or '?'}; {f.count} input(s), first #{f.case.index} ({f.case.origin}, "
                 f"stage {f.case.stage}); {'minimal after ' + str(f.tries) + ' runs' if f.minimal else 'not shrunk'}"]
    for name, text in sorted(case.files.items(), key=lambda kv: kv[0] != case.target):
        if f.minimal and name != case.target and text == f.case.files.get(name) and len(text) > 400:
            out.append(f"    {name}: (unchanged, {len(text)} chars)")
            continue
        out.append(f"    {name}:")
        out.extend(show(text))
    return out


def save(result: Campaign, folder: Path) -> None:
    for k, f in enumerate(result.failures, 1):
        o = f.outcome
        what = re.sub(r"[^A-Za-z0-9]+", "-", o.what)[:40].strip("-")
        d = folder / f"{result.kind}-{k:03d}-{o.kind}-{what}"
        (d / "original").mkdir(parents=True, exist_ok=True)
        case = f.minimal or f.case
        for name, text in case.files.items():
            (d / name).write_text(text, encoding="utf-8", errors="surrogatepass")
        for name, text in f.case.files.items():
            (d / "original" / name).write_text(text, encoding="utf-8", errors="surrogatepass")
        (d / "failure.txt").write_text(
            f"{o.kind}: {o.detail}\nat: {o.place}\ninputs: {f.count}\n"
            f"found: grammar {result.kind}, seed {result.seed}, input #{f.case.index} ({f.case.origin}), "
            f"stage {f.case.stage}{', CLI' if f.case.cli else ''}\n"
            f"rerun: amarlc explain {case.mission}   (from this folder)\n\n{o.trace}",
            encoding="utf-8", errors="surrogatepass")


def report(result: Campaign, jobs: int, timeout: float) -> list[str]:
    c = result.counts
    rate = result.inputs / result.seconds if result.seconds else 0.0
    out = [f"grammar {result.kind}: {result.inputs} inputs in {result.seconds:.0f} s ({rate:.1f}/s, {jobs} jobs, "
           f"seed {result.seed}); shrinking the failures {result.shrink_seconds:.0f} s",
           f"  ok {c['ok']}, rejected {c['rejected']}; crashes {c['crash']}, hangs over {timeout:g} s {c['hang']}, "
           f"unlocated {c['unlocated']}",
           f"  stages: front end {result.stages['front']}, explain {result.stages['explain']}, "
           f"CLI {result.stages['cli']} (CLI crashes {c['cli crash']}, hangs {c['cli hang']}); "
           f"slowest in-process input {result.slowest:.1f} s of CPU; workers replaced {result.restarts}"]
    if result.failures:
        out.append(f"  distinct failures: {len(result.failures)}")
        for k, f in enumerate(result.failures, 1):
            out.extend(failure_lines(k, f))
    return out


def one(kind: str, args) -> int:
    """Input `args.input` of the campaign: its files and outcome (and its minimal reproducer, when it fails)."""
    case = make_case(kind, args.seed, args.input, args.full_share, args.cli_share)
    with Pool(1, Settings(args.timeout, args.memory_mb)) as pool:
        (_, outcome, cli), = run_cases([case], pool)
        print(f"input #{args.input} of grammar {kind}, seed {args.seed} ({case.origin}, stage {case.stage}): "
              f"{outcome.kind} {outcome.detail}")
        for o in (outcome, cli):
            if o is not None and o.kind in FAILURES:
                small = None
                if not args.no_shrink:
                    (_, reply, _), = pool.run([("minimise", case, o, args.shrink_budget)], args.shrink_budget + 60)
                    small = reply
                f = Failure(case, o, minimal=small[0] if small else None, tries=small[1] if small else 0)
                print("\n".join(failure_lines(1, f)))
                print(o.trace)
                return 1
    for name, text in case.files.items():
        print(f"    {name}:")
        print("\n".join(show(text, most=40)))
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grammar", choices=[*KINDS, "all"], default="mission")
    ap.add_argument("-n", type=int, default=10_000, help="inputs per grammar")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--timeout", type=float, default=10.0, help="CPU seconds per input")
    ap.add_argument("--memory-mb", type=int, default=2048, help="address-space cap per worker")
    ap.add_argument("--full-share", type=float, default=0.2, help="share of inputs through all of explain")
    ap.add_argument("--cli-share", type=float, default=0.002, help="share of inputs also through the CLI")
    ap.add_argument("--shrink-budget", type=float, default=60.0, help="seconds to shrink each distinct failure")
    ap.add_argument("--seconds", type=float, help="per grammar: start no input after this many seconds")
    ap.add_argument("--no-shrink", action="store_true")
    ap.add_argument("--save", type=Path, help="write each distinct failure's reproducer to this folder")
    ap.add_argument("--input", type=int, metavar="I", help="run input I alone, print it and its outcome")
    args = ap.parse_args()
    kinds = KINDS if args.grammar == "all" else (args.grammar,)
    if args.input is not None:
        sys.exit(one(kinds[0], args))
    failed = False
    last = [0.0]

    def progress(result: Campaign) -> None:
        now = time.monotonic()
        if now - last[0] > 60:
            last[0] = now
            c = result.counts
            print(f"  {result.kind}: {result.inputs}/{args.n}, crashes {c['crash']}, hangs {c['hang']}, "
                  f"unlocated {c['unlocated']}", file=sys.stderr, flush=True)

    with Pool(args.jobs, Settings(args.timeout, args.memory_mb)) as pool:
        for kind in kinds:
            result = campaign(args.n, kind, args.seed, full_share=args.full_share, cli_share=args.cli_share,
                              shrink=not args.no_shrink, shrink_budget=args.shrink_budget, progress=progress, pool=pool,
                              seconds=args.seconds)
            if result.inputs < args.n:
                print(f"grammar {kind}: stopped at the time budget ({args.seconds:g} s) after {result.inputs} of "
                      f"{args.n} inputs")
            print("\n".join(report(result, args.jobs, args.timeout)), flush=True)
            if args.save and result.failures:
                save(result, args.save)
                print(f"  reproducers saved in {args.save}/")
            failed |= bool(result.failures)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
