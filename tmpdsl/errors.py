"""The registry of diagnostic codes: one stable code per kind of problem (mypy's errorcodes.py
is the model).

Each code is an `ErrorCode`: the code itself (a `str`, so `diagnostic.code == "E0503"` and
JSON output keep working), a one-line description and, where it helps, a longer explanation;
its name is the constant it is assigned to. `REGISTRY` maps each code to its entry; `tmpc explain-code CODE` prints
one, and `docs/diagnostics.md` lists them all (a test keeps the page equal to the registry).

Numbering: E01xx syntax, E02xx names, E03xx types and values, E04xx geometry and motion,
E05xx realizability, limits and restrictions, E06xx command-line inputs, E07xx internal;
warnings use W and the same hundreds. Adding a code is one line at the end of its group:
`NAME = code("E0504", "what it means")`.
"""

from __future__ import annotations

from typing import final


CATEGORIES: dict[str, str] = {
    "01": "Syntax",
    "02": "Names",
    "03": "Types and values",
    "04": "Geometry and motion",
    "05": "Realizability, limits and restrictions",
    "06": "Command-line inputs",
    "07": "Internal",
}


@final
class ErrorCode(str):
    """A diagnostic code with its documentation; compares and hashes as the code text."""

    description: str
    explanation: str

    def __new__(cls, code: str, description: str, explanation: str = "") -> ErrorCode:
        if not (len(code) == 5 and code[0] in "EW" and code[1:].isdecimal()):  # [EW]\d{4}
            raise ValueError(f"an error code is E or W and four digits, not {code!r}")
        self = super().__new__(cls, code)
        self.description = description
        self.explanation = " ".join(explanation.split())
        return self

    @property
    def code(self) -> str:
        return str(self)

    @property
    def name(self) -> str:
        """The module constant that holds this code (`UNSUPPORTED` for E0503)."""
        return next(k for k, v in globals().items() if v is self)

    @property
    def severity(self) -> str:
        return "warning" if self.startswith("W") else "error"

    @property
    def category(self) -> str:
        return CATEGORIES.get(self[1:3], "Other")

    def __reduce__(self) -> tuple[object, tuple[str]]:
        # Unpickled (by a Dask worker, say) as the registry's own entry.
        return lookup, (str(self),)

    def __repr__(self) -> str:
        return f"ErrorCode({str(self)!r}, {self.name!r})"


REGISTRY: dict[str, ErrorCode] = {}


def code(value: str, description: str, explanation: str = "") -> ErrorCode:
    """Register a code (its name is the constant it is assigned to); each code once."""
    if value in REGISTRY:
        raise ValueError(f"error code {value} is registered twice")
    entry = ErrorCode(value, description, explanation)
    REGISTRY[value] = entry
    return entry


def lookup(value: str) -> ErrorCode:
    """The registered entry of a code (KeyError when there is none)."""
    return REGISTRY[value]


def find(text: str) -> ErrorCode | None:
    """A code by its text or constant name, case-insensitively (`e0503`, `unsupported`)."""
    wanted = text.strip().upper()
    if wanted in REGISTRY:
        return REGISTRY[wanted]
    return next((c for c in REGISTRY.values() if c.name == wanted), None)


def suggest(text: str) -> str | None:
    """The registered code nearest to a mistyped one, for a did-you-mean."""
    import difflib  # here: only a mistyped code needs it (start-up, issue #13)

    wanted = text.strip().upper()
    names = {c.name: str(c) for c in REGISTRY.values()}
    close = difflib.get_close_matches(wanted, [*REGISTRY, *names], n=len(names), cutoff=0.6)
    # The same characters in another order (E0530 for E0503) beat a one-digit difference.
    close.sort(key=lambda c: sorted(c) != sorted(wanted))
    return names.get(close[0], close[0]) if close else None


def explain(entry: ErrorCode) -> str:
    """What `tmpc explain-code` prints: the code, its name and category, its description and
    explanation."""
    lines = [f"{entry} ({entry.name}, {entry.severity}): {entry.description}",
             f"category: {entry.category}"]
    if entry.explanation:
        import textwrap

        lines += ["", textwrap.fill(entry.explanation, width=88)]
    return "\n".join(lines) + "\n"


def codes_markdown() -> str:
    """The table of every code for docs/diagnostics.md, one section per category."""
    out: list[str] = []
    category = None
    for entry in sorted(REGISTRY.values(), key=lambda c: (c[1:3], c[0], str(c))):
        if entry.category != category:
            category = entry.category
            out += ["", f"### {category}", "", "| code | name | meaning |", "|---|---|---|"]
        detail = entry.description + (f". {entry.explanation}" if entry.explanation else "")
        escaped = detail.replace("|", "\\|")
        out.append(f"| `{entry}` | `{entry.name}` | {escaped} |")
    return "\n".join(out[1:]) + "\n"


# Syntax
SYNTAX = code("E0101", "unexpected token or character",
              "The parser stopped at something the grammar does not allow here; the message "
              "lists what could come instead. After an error the parser skips to the next "
              "declaration and goes on, so one run reports each independent syntax error.")
UNEXPECTED_EOF = code("E0102", "the input ended early",
                      "A block or expression is not finished at the end of the file, typically "
                      "a missing `}` or an operator without its right operand.")
BAD_NUMBER = code("E0103", "malformed numeric literal")
BAD_STRING = code("E0104", "unterminated or malformed string")
TOO_DEEP = code("E0105", "brackets nested too deeply, or a statement too long, to parse",
                "The parser accepts at most 200 levels of `(` and `[` and 10,000 tokens in "
                "one statement (or top-level declaration); deeper or longer input is refused "
                "rather than risk unbounded recursion in the later stages.")

# Names
UNKNOWN_NAME = code("E0201", "a reference to an undeclared name",
                    "The message suggests the nearest declared name of the right kind. Names "
                    "live in one spec-wide namespace (params, types, regions, places, agents, "
                    "variables, actions, goals...); action parameters and an agent's own "
                    "variables are local to their action or agent.")
DUPLICATE_NAME = code("E0202", "a name declared twice in one scope")
WRONG_KIND = code("E0203", "a name of the wrong kind (a region where a place is needed, ...)")
ROBOT_COUNT = code("E0204", "not exactly one robot block")
MISSING_MEMBER = code("E0205", "a required part is missing (a start, body, roadmap, goal...)")
BAD_INDEX = code("E0206", "an agent index out of range, or an index on a lone agent")
UNKNOWN_FIELD = code("E0207", "`.x` that names no field")

# Types and values
TYPE_MISMATCH = code("E0301", "an operand or assignment of the wrong type")
NOT_BOOLEAN = code("E0302", "a goal, requirement, assumption or `pre` that is not boolean")
BAD_RANGE = code("E0303", "an empty range LO..HI, or an initial value outside it")
NOT_CONSTANT = code("E0304", "a number is required, something else is given",
                    "Sizes, counts, coordinates, steps and ranges are folded to numbers when "
                    "the spec is checked: they may use params and arithmetic, but not state "
                    "(variables, places, agents).")
BAD_OVERRIDE = code("E0305", "a `-D NAME=VALUE` that names no param or does not fit",
                    "`-D` overrides a `param` by name; the value must be a number of the "
                    "param's kind (an integer param takes an integer).")
DIVISION = code("E0306", "division by zero or by a non-constant")
ROBOT_STATE_IN_ASSUME = code(
    "E0307", "an `assume always` that mentions the robot's state",
    "An `always` assumption restricts the environment's moves; if it read the robot's place, "
    "position or variables, the robot could make the environment's assumption false and win "
    "by cornering it. Say what the environment does, not what the robot does.")
OUTLINE_ERROR = code("E0308", "a bad outline: an unknown action, argument or `?x` use")
BAD_ASSIGN = code("E0309", "an assignment to something that is not a variable")
BAD_ARGUMENT = code("E0310", "the wrong number or kind of arguments")
NUMBER_RANGE = code("E0311", "a number that is not finite or larger than 10^15 in magnitude",
                    "Every literal and every folded constant (a param, arithmetic on params, "
                    "ceil/floor/round) must be finite and at most 10^15 in absolute value, "
                    "where reals still hold integers exactly.")
COST_BELOW_UNIT = code("W0301", "a real change of an integer variable smaller than one unit",
                       "A real assigned to an integer variable is rounded down, so a cost below "
                       "one unit costs a whole one (and a gain below one is lost). Declare a "
                       "finer resolution (`var energy: 0..10 step 0.1`) or scale the cost.")

# Geometry and motion
BAD_RECT = code("E0401", "an inverted or empty rectangle")
OUT_OF_BOUNDS = code("E0402", "a place, region or cell outside the bounds")
BAD_CELLS = code("E0403", "`cells C x R` that are not positive integers")
NOT_ON_GRID = code("E0404", "on a grid roadmap, a named place not on a cell centre",
                   "A `roadmap grid H` places the robot's milestones on the centres of H x H "
                   "cells; a named place must be one of them. The note gives the nearest centre.")
IN_COLLISION = code("E0405", "a place or a link in collision",
                    "The robot's body at that place (or along that link) overlaps an obstacle "
                    "or leaves the bounds. Move the place, or shrink the body.")
URDF_ERROR = code("E0406", "a missing or malformed URDF file, or unknown links")
ROADMAP_ERROR = code("E0407", "a roadmap that cannot be built as asked")

# Realizability, limits and restrictions
UNREALIZABLE = code("E0501", "no policy wins every play (exit status 3)",
                    "Whatever the robot does, the environment can keep it from the goal or "
                    "make it break a requirement, within its assumptions. The compile prints "
                    "the environment's counter-play in the spec's names.")
LIMIT = code("E0502", "a time or memory limit was reached (exit status 4)",
             "The engine gave up before deciding: --timeout passed, the game is larger than "
             "the engine's budget, or the engine asked for with --engine does not decide the "
             "spec's objective (GR(1): several goals, `always eventually`; docs/gr1.md). Try "
             "another --engine, a coarser grid or fewer samples.")
UNSUPPORTED = code("E0503", "a construct the compiler does not support yet",
                   "The language has the construct, but no engine takes it yet. `tmpc check` "
                   "and the language server refuse it with the same span as the compile. "
                   "docs/language.md marks each such construct.")
NO_INITIAL_STATE = code("E0504", "no initial state satisfies the assumptions",
                        "The robot's start, the agents' starts and the `assume ... initially` "
                        "and `assume always` bodies exclude every state, so every verdict would "
                        "hold vacuously. The error points at the assumptions that cannot hold "
                        "together.")
ENVIRONMENT_CORNERED = code("E0505", "the environment can be cornered into breaking its assumptions",
                            "In a state the agents can reach whatever the robot does, no move of "
                            "theirs keeps the `assume always` bodies. Such plays count as won by "
                            "the robot, so a policy could win by cornering the environment "
                            "(Spectra's well-separation). Weaken the assumption, or mark the line "
                            "with `# tmpc: allow deadlock` if those plays are intended.")
REQUIREMENT_NEVER_INITIAL = code("E0506", "a requirement false in every initial state")
GOAL_UNSATISFIABLE = code("E0507", "a goal that no state satisfies")
GOAL_UNREACHABLE = code("E0508", "a goal that holds only where the robot can never be",
                        "From its start, along the placement graph and within its variables' "
                        "ranges, the robot never reaches a state in which the goal can hold: "
                        "often a goal place in another component of the placement graph.")
FAIRNESS_UNSATISFIABLE = code("E0511", "a fairness assumption that no state satisfies",
                              "`assume NAME: always eventually E` with E false in every state: "
                              "every play is unfair, so every play counts as won by the robot "
                              "and \"realizable\" would hold vacuously.")
ACTION_NEVER_ENABLED = code("W0501", "a robot action never enabled where the robot can be")
UNREALIZABLE_CAUSE = code("E0509", "why a spec is unrealizable, found with the robot alone (`tmpc explain`)",
                          "Before any game is solved: the goal in another component of the "
                          "placement graph, an energy budget below the cheapest path's cost, or "
                          "an outline no action sequence follows to the goal.")
UNREALIZABLE_CORE = code("E0510", "a statement of the minimal unrealizable core (`tmpc explain`)",
                         "The core's statements, with every other requirement, goal, agent and "
                         "outline left out, are unrealizable; leaving out any one of them makes "
                         "them realizable. Shown as a note. Also at each `assume initially` "
                         "when some initial state is won, so restricting the initial states "
                         "repairs the spec.")

INTERNAL = code("E0700", "an internal error in tmpc (exit status 70)",
                "A fault in tmpc, not in the spec: please report it with the spec.")
