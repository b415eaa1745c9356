"""Every diagnostic code amarlc can emit, what it means and what to do about it.

A code names a kind of mistake, not one message: the CLI prints it (`error[E0201]`), the language
server publishes it, and `docs/errors.md` (generated from this table by `python -m amarlc.codes`)
explains it. Codes are stable: a code is never reused for another kind of mistake.

Ranges: E00 files and the command line, E01 syntax, E02 domains, E03 grid maps and matrices, E04
mission goals, E05 English requirements, E06 existing models and PCTL, E07 the generated model and
its size, E08 masks and the runner, E09 amarlc itself; W for warnings, in the same ranges.
"""

from __future__ import annotations

# code -> (title, explanation)
CODES: dict[str, tuple[str, str]] = {
    # --- files and the command line -----------------------------------------------------------------
    "E0001": ("file not found", "A file named on the command line or in a `uses`, `routes from` or import statement "
              "does not exist. Paths in a mission or domain are relative to the file that names them."),
    "E0002": ("file cannot be read", "The file exists but cannot be read: no permission, not UTF-8 text, a folder, "
              "a device or pipe rather than a regular file, or larger than amarlc reads."),
    "E0003": ("output folder refused", "amarlc replaces an output or run folder only when it does not exist, is "
              "empty, or holds nothing but files amarlc wrote (those its `.amarlc-output` marker lists), and never "
              "one that holds an input of the run (the mission, its domain, map, matrix or model, a mask file) or "
              "the current folder. The message names what is in the way: move it, or choose another `-o` "
              "(docs/files.md)."),
    "E0004": ("bad option value", "A command-line option has a value outside its range (for example `--seeds 0`)."),
    "E0005": ("nothing to synthesise", "`amarlc pareto` needs a mission over a domain that states a trade-off or an "
              "objective to minimise or maximise; `amarlc check` checks a mission without one. A front over the "
              "probability of completing (a mission that can fail) needs Storm's whole model: not when the search "
              "engine answered without building it (`--engine sparse`)."),
    "E0006": ("output path cannot be written", "amarlc cannot create the output folder or file there: the path "
              "goes through a file, lies in /proc, /sys or on a read-only file system, permission is denied, or "
              "the disk is full. Nothing was written. Choose an `-o` in a folder you can write to."),
    # --- syntax -------------------------------------------------------------------------------------------
    "E0101": ("syntax error", "The file does not follow the grammar at this point; the message lists what could "
              "come next. docs/domain-language.md and docs/requirements.md give the grammar by example."),
    "E0102": ("file ends too early", "The file stops in the middle of a statement or sentence (a missing final "
              "'.', a route without its target, ...)."),
    "E0103": ("unknown word", "A word here is not one amarlc knows, and it is close to a keyword: most likely a "
              "misspelling (the hint names the keyword)."),
    "E0104": ("number too large", "A number has more digits or a larger magnitude than amarlc and Storm hold: "
              "numbers are at most 10^15 (and 40 digits), step bounds at most 1,000,000, counts at most "
              "1,000,000; values derived from them (a cost times a multiplier) must stay within 10^15 too. "
              "docs/missions.md lists the limits."),
    "E0105": ("nested too deeply", "Conditions (not, and, or in parentheses), expressions in braces and PCTL "
              "formulas nest at most 100 levels deep: split the condition into simpler ones."),
    "E0106": ("not an amarlc file", "The file contains a character amarlc does not accept anywhere (a control "
              "character such as NUL or ESC), or a name or path in it does (a control character, a line "
              "separator, a bidirectional override): these would reach generated files and terminals."),
    # --- domains ------------------------------------------------------------------------------------------
    "E0201": ("unknown location", "A location is used (in a route, a zone, a start, a flag) but never declared."),
    "E0202": ("unknown agent type", "An agent or a per-type override names an agent type that is not declared."),
    "E0203": ("unknown cost", "A route or multiplier uses a cost that is not declared with `cost NAME`."),
    "E0204": ("duplicate name", "Locations, zones, costs, agent types, agents and flags share one namespace; "
              "each name may be declared once."),
    "E0205": ("name not allowed", "A name that reaches the generated model must be an identifier (letters, digits, "
              "'_', not starting with a digit) and must not be a keyword of PRISM or Storm or a name amarlc uses "
              "itself (done, risk, visits..., see docs/encoding.md)."),
    "E0206": ("number out of range", "Risk and damage are probabilities in [0, 1]; costs, rewards and multipliers "
              "are not negative; divisors are positive. A multiplier or override can push a value out of range."),
    "E0207": ("not a number", "A number was expected here."),
    "E0208": ("route not allowed", "A route cannot lead from a location to itself, and two routes between the same "
              "locations in the same direction need names (`route north: a -> b`)."),
    "E0209": ("start not allowed", "An agent must start at a declared location its type may enter; start markers "
              "in a map must agree with the domain's agents."),
    "E0210": ("unreachable", "A flag (or a location a goal needs) cannot be reached by any agent from its start."),
    "E0211": ("missing declaration", "A domain needs at least one location and one agent."),
    "E0212": ("conflicting statements", "Two statements say different things about the same thing (the movement "
              "rule twice, two maps, an attribute given twice, a built-in attribute declared as a cost)."),
    # --- grid maps and matrices ---------------------------------------------------------------------------
    "E0301": ("unknown map symbol", "A map cell holds a character that is neither a default symbol (`#` wall, `.` "
              "floor, `+` door, `*` flag, a letter, a digit) nor declared in the map's legend."),
    "E0302": ("room layout", "Every room is one connected area with exactly one name: a room without a letter, two "
              "letters in one area, or one letter in two areas."),
    "E0303": ("map not connected", "Some rooms cannot be reached from the others through doors."),
    "E0304": ("legend entry", "A legend entry is defined twice, or a door has an attribute other than risk and "
              "damage."),
    "E0305": ("matrix shape", "A Matrix World View is square, with one row and column per location (and as many "
              "names as rows)."),
    "E0306": ("matrix cell", "A cell is [feasible, reward, risk] with feasible 0 or 1."),
    "E0307": ("empty map", "The map has no rows."),
    # --- mission goals ------------------------------------------------------------------------------------
    "E0401": ("no goal", "A mission over a domain needs a goal: without one it never completes."),
    "E0402": ("not a goal", "This sentence is not a goal form amarlc knows, or a goal takes a phrase goals cannot "
              "have (a probability, a time bound, a policy). The hint gives the forms."),
    "E0403": ("goal needs a domain", "Mission goals speak of locations and flags: a mission that `uses model` "
              "states requirements on the model's labels instead."),
    "E0404": ("count out of range", "A visit count or a number of flags must be at least 1 and no more than exist."),
    "E0405": ("goal and cap disagree", "A goal asks for more visits of a location than a cap allows."),
    "E0406": ("requirement ID", "A requirement ID must be a new identifier (not `mission`, which amarlc uses for "
              "the completion check)."),
    # --- English requirements -----------------------------------------------------------------------------
    "E0501": ("unknown noun", "A word does not name an agent, agent type, location, kind, zone, flag, cost or "
              "reward structure of the domain (or label of the model)."),
    "E0502": ("bound out of range", "A probability bound lies outside [0, 1] or can never be met (greater than 1), "
              "or a probability is given exactly (`with probability 0.5`): only 0 and 1 are bounds."),
    "E0503": ("conflicting phrases", "A requirement gives two probability bounds, two time bounds, or names the "
              "policies twice (`maximum` and `under every policy`), or gives an expected value exactly."),
    "E0504": ("empty step interval", "A step interval has its start after its end, or asks for less than 0 steps "
              "(or a cost bound below 0)."),
    "E0505": ("scope", "A scope opens and closes on the same condition, or is given where it does not apply (to an "
              "expected reward)."),
    "E0506": ("not supported", "This combination of pattern, scope and bounds has no translation; the message "
              "says why and docs/requirements.md lists what is supported. Among them, on a Markov automaton: an "
              "until with a lower time bound whose left side is not `true` (`P holds until S between t1 and t2`: "
              "Storm's method for it ignores P, so its value would be that of `S holds between t1 and t2`), and an "
              "expected reward at a time or within a time (Storm computes neither there)."),
    "E0507": ("count", "A count names more agents or flags than exist."),
    "E0508": ("trade-off", "A trade-off needs different objectives."),
    "E0509": ("wrong subject", "Only the mission is complete or over; only agents are damaged or at places."),
    "E0510": ("double negative", "A sentence says 'no ... never' (or 'no ... shall leave'): say it positively."),
    "E0511": ("too large to expand", "A lower step bound (`after k steps`, `between k and l steps`) is written "
              "for Storm as k nested next-steps, and `at most k times` as a chain of 2k + 1 until-operators: k is "
              "at most 100 for step bounds and 20 for occurrences (docs/missions.md, limits)."),
    "E0512": ("time bound", "A step or time bound, or the limit of a cost bound (`before the battery used exceeds "
              "K`, `after the utility reaches B`), names a constant the model does not have (or a Boolean, or one "
              "with no value; a domain has none), is not a whole number on a discrete-time model, uses a unit of "
              "time on a discrete-time model or on a CTMC whose unit is not declared (`uses model \"x.sm\" with "
              "time in seconds`), or names an unknown unit (docs/requirements.md, CTMCs)."),
    "E0514": ("multi-objective form", "A multi-objective requirement (achievability, 'What is the maximum ... "
              "while ...', a trade-off over probabilities) names an objective Storm's multi-objective engine does "
              "not take (a nested or scoped pattern, 'in the next step', a lower step bound, a bounded 'always', "
              "'infinitely often', an expected reward at a step), says 'maximum'/'minimum' in a threshold, is "
              "asked of a Markov chain (no policies), or is a trade-off over probabilities on a domain (whose "
              "fronts are weighted sums of costs until the mission is complete). The message names the construct "
              "and the nearest form that is taken (docs/requirements.md, multi-objective requirements)."),
    # --- existing models and PCTL -------------------------------------------------------------------------
    "E0601": ("model cannot be used", "Storm cannot parse the model, or its constants are undefined or unknown."),
    "E0602": ("PCTL syntax", "Storm cannot parse the property, or it names something the model does not have."),
    "E0603": ("unknown label or reward", "The model has no such label or reward structure."),
    "E0604": ("condition over a model", "With `uses model`, conditions are the model's labels in quotes or "
              "expressions over its variables in braces; a mission over a domain says its conditions in words "
              "(braces are for a model's own variables, which a generated model does not have)."),
    "E0605": ("filter not supported", "A PCTL `filter(...)` other than `filter(min|max|avg, <query>, <states>)`: "
              "Storm's Python interface evaluates the formula inside a filter and ignores the filter, so amarlc "
              "computes those three itself from the per-state values and refuses the others (forall, exists, "
              "sum, count, argmin, ...), whose value would be wrong. Say it in English ('From every state where "
              "X, ...') or write the inner formula."),
    "E0606": ("multi-objective PCTL", "A PCTL `multi(...)` must have no `=?` objective (achievability), exactly one "
              "(a numerical query) or only `=?` objectives (a Pareto query, which amarlc computes from the English "
              "'Trade off ... against ...' so that it can give the front's policies)."),
    "E0607": ("expression type", "An expression in braces mixes conditions and numbers where PRISM and Storm do "
              "not: `&`, `|`, `!`, `=>`, `<=>` and the condition of `? :` join conditions; `+ - * / ^`, the "
              "comparisons and the functions take numbers, `mod` and `%` integers (PRISM's `/` divides exactly, so "
              "its value is a real number); `=` and `!=` compare two numbers or two conditions; and what the braces "
              "hold must be a condition (`{s}` for an integer `s` is not: write `{s = 1}`). The types are the "
              "model's own (its variables, constants and formulas)."),
    "E0608": ("expression not supported", "An expression in braces uses a construct amarlc does not take, and the "
              "message names it: chained comparisons (`a < b < c`, which Storm's parser refuses and PRISM reads "
              "as comparing a condition with a number), chained `^` or `%` (Storm's parser refuses them), or a "
              "function PRISM and Storm do not have. docs/requirements.md lists the expression language."),
    "E0609": ("unnamed reward structure", "`the expected reward ...` (`the expected total reward`, `the long-run "
              "average reward`) is the model's unnamed reward structure (`rewards ... endrewards`, as in many PRISM "
              "case studies), Storm's `R` without a name. It is said when that is the model's only reward "
              "structure: refused when the model has none, and when it has named ones too (then name one; Storm's "
              "`R` without a name is not one structure once several are built, and its property language has no "
              "name for the unnamed one, so give it a name in the model to use it), and in a cost bound "
              "(`before the reward exceeds c`), which takes a named structure."),
    # --- the generated model ------------------------------------------------------------------------------
    "E0701": ("generated name clash", "A name of the domain or mission is needed for something else in the "
              "generated model; rename the declaration."),
    "E0702": ("model too large", "The model has more states, or would need more memory, than the limits allow "
              "(`--max-states`, `--memory`; by default what the machine has). amarlc estimates the size before "
              "Storm builds anything; the message says what to change: fewer visits or agents, merged locations, "
              "another engine (`--engine search` answers deterministic domains without building the model), or "
              "higher limits."),
    "E0703": ("memory limit too high", "`--memory` asks for more memory than the machine has: amarlc could not keep "
              "that limit (a model that fits it would be killed, not refused). Give at most the machine's memory, or "
              "leave the option out (the default is 80 % of the memory available)."),
    # --- masks and the runner -----------------------------------------------------------------------------
    "E0801": ("not a mask file", "The file is not an `amarlc-masks/1` table (JSON or npz), or it is damaged."),
    "E0802": ("no learners' world", "The runner cannot build a world for this mission (it uses an existing model, "
              "or it is beyond the runner's limits)."),
    "E0803": ("run folder", "The run cannot start or resume in this folder (nothing to resume, a different run, a "
              "damaged file, an unfinished seed)."),
    "E0804": ("hyperparameter", "A `--set name=value` names no hyperparameter or gives a value out of range."),
    "E0805": ("no masks", "The selected policy cannot be turned into masks (no trade-off, or do not deploy), or the "
              "mask table has none for the mode asked for (`--mode any-order` and `--mode permissive` read the "
              "crossing budgets, which a policy whose runs cycle or add up past a bound does not have). `amarlc "
              "train` and `sweep` exit with 2; `amarlc masks` says it with its verdict and exits with 1."),
    "E0806": ("sweep file", "A sweep file (`amarlc sweep SWEEP.toml`) has an unknown key, a value of the wrong kind, "
              "or an unknown algorithm or mask mode; the message names the closest known one."),
    "E0807": ("Ray", "`amarlc sweep --ray` needs the optional extra (`pip install 'amarlc[ray]'`) and a Ray cluster "
              "it can reach whose nodes run the same amarlc; or a Ray task failed."),
    "E0808": ("environment to check", "`amarlc masks --check-ground ENV` takes `grid` (a mask file with a grid) or "
              "a PettingZoo parallel environment as `module:factory` or `file.py:factory`; the module cannot be "
              "imported, has no such factory, the factory failed, or it did not return an environment."),
    # --- amarlc itself --------------------------------------------------------------------------------------
    "E0901": ("internal error", "amarlc or Storm failed on something amarlc generated. This is a bug in amarlc, not "
              "in your input: please report it with the files and the command (rerun with --debug)."),
    # --- warnings -----------------------------------------------------------------------------------------
    "W0201": ("listed twice", "A zone or kind lists a location twice."),
    "W0301": ("door leads nowhere", "A door touches fewer than two rooms; it is ignored."),
    "W0302": ("matrix cell ignored", "An infeasible cell has a reward or risk, or a diagonal cell marks staying as "
              "a move; amarlc ignores it (as the thesis's Algorithm 4 does)."),
    "W0501": ("always holds", "Every probability satisfies this bound, so the requirement always holds."),
    "W0502": ("never holds", "Expected costs and rewards are never negative, or no route can damage an agent: the "
              "requirement cannot hold (or its condition is never true)."),
    "W0503": ("unusual bound direction", "An upper bound on the probability that something never (or always) "
              "holds is rarely what is meant; the message says what to write instead."),
    "W0504": ("depends on the policy", "On an MDP a question's answer depends on the policy; amarlc reports the "
              "maximum probability or the minimum expected value (say which you mean)."),
    "W0505": ("met by stopping", "With 'agents may stop', a requirement 'there is a policy' holds under the policy "
              "that stops at once, which never completes the mission (an upper bound on a cost until the mission is "
              "over, a lower bound on the probability that something never happens); amarlc reports its value on "
              "the deployed policy beside it."),
    "W0601": ("initial state only", "Storm evaluates a PCTL state formula in the initial state only, so '!a | P...' "
              "does not mean 'whenever a'."),
    "W0602": ("several initial states", "The model has more than one initial state: a requirement holds only if it "
              "holds in every one (amarlc checks each), and a question reports the least and the greatest value over "
              "them, with each initial state's value in results.json when the sparse engine answered."),
}


def title(code: str) -> str:
    return CODES[code][0]


def errors_markdown() -> str:
    """docs/errors.md: every code, its title and what to do."""
    out = ["# Diagnostic codes", "",
           "Every error and warning amarlc reports carries a code, printed as `error[E0201]` or `warning[W0501]` "
           "and published by the language server. Exit codes: 2 for an error in the input, 3 for an internal "
           "error (E0901). This file is generated from `amarlc/codes.py` (`python -m amarlc.codes`).", ""]
    section = None
    sections = {"E00": "Files and the command line", "E01": "Syntax", "E02": "Domains",
                "E03": "Grid maps and matrices", "E04": "Mission goals", "E05": "English requirements",
                "E06": "Existing models and PCTL", "E07": "The generated model", "E08": "Masks and the runner",
                "E09": "amarlc itself", "W": "Warnings"}
    for code, (name, text) in CODES.items():
        key = "W" if code.startswith("W") else code[:3]
        if key != section:
            section = key
            out += [f"## {sections[key]}", ""]
        out += [f"### {code}: {name}", "", text, ""]
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    print(errors_markdown(), end="")
