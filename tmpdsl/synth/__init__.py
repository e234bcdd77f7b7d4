"""Synthesis front door: a Game -> a SynthOutcome (realizable with a Policy, unrealizable with
an explanation, or a limit), by the engine asked for or by whichever decides first.

Engines: `exact` (`tmpdsl.synth.exact`, complete: its answer, either way, is a decision) and
`cegis` (`tmpdsl.synth.cegis`, the paper's counterexample-guided search: "realizable" is a
decision, "gave_up" is not, and CEGIS never reports unrealizable), and `ranked`
(`tmpdsl.synth.ranked`, one backward pass over the DistanceToGoal DAG with per-agent product
sets: sound and incomplete like CEGIS), and `symbolic` (`tmpdsl.synth.symbolic`, BDDs over
the state's bits: complete, its cost follows the game's structure). `auto` tries the ranked
engine first (a fraction of a second where the game has its shape), then the exact engine
when the game is small enough for it to answer faster (see `AUTO_EXACT_STATES`), and
otherwise the symbolic engine, which decides either way.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import field
from typing import TYPE_CHECKING, Any, Literal

from tmpdsl.game.game import Game
from tmpdsl.limits import LimitExceeded
from tmpdsl.synth.policy import MemoryPolicy, Policy
from tmpdsl.tree import Record, record

if TYPE_CHECKING:
    from tmpdsl.game.vectorize import Vectorizer
    from tmpdsl.synth import exact

Status = Literal["realizable", "unrealizable", "limit"]
EngineChoice = Literal["auto", "ranked", "cegis", "exact", "symbolic"]
# progress(engine, stage, step, total): engines report their rounds through this.
Progress = Callable[[str, str, int, "int | None"], None]

# Below this many states the exact engine's vectorized fixpoint answers in a fraction of a
# second, as fast as the symbolic engine there (measured on the kitchens: even at 1.8 M
# states), so `auto` asks it first; above, the symbolic engine decides.
AUTO_EXACT_STATES = 2_000_000


@record
class SynthOutcome(Record):
    status: Status
    policy: Policy | MemoryPolicy | None  # MemoryPolicy: GR(1) games
    decided_by: str | None  # "exact" / "cegis"; None for a limit
    stats: dict[str, object] = field(default_factory=dict)
    explanation: tuple[str, ...] = ()  # why unrealizable, in the spec's names
    message: str = ""  # what limit was hit
    solved: object = None  # unrealizable by the symbolic or the exact engine: its complete solve (the short form's trap)


class _Deadline:
    def __init__(self, timeout: float | None):
        self.at = None if timeout is None else time.monotonic() + timeout

    def remaining(self) -> float | None:
        return None if self.at is None else self.at - time.monotonic()

    def passed(self) -> bool:
        return self.at is not None and time.monotonic() >= self.at


def _engine_progress(progress: Progress | None, engine: str) -> Callable[[str, int, int | None], None] | None:
    if progress is None:
        return None

    def report(stage: str, step: int, total: int | None) -> None:
        progress(engine, stage, step, total)

    return report


def _run_exact(game: Game, deadline: _Deadline, progress: Progress | None,
               stats: dict[str, object]) -> SynthOutcome:
    from tmpdsl.synth import exact

    t0 = time.monotonic()
    try:
        result = exact.solve(game, deadline=deadline.at, progress=_engine_progress(progress, "exact"))
    except exact.LimitExceeded as e:
        stats["exact_s"] = time.monotonic() - t0
        return SynthOutcome("limit", None, None, stats, (), f"exact engine: {e}")
    stats["exact_s"] = time.monotonic() - t0
    stats["exact"] = dict(result.stats)
    stats["iterations"] = result.iterations
    stats["winning"] = result.winning_count
    if result.realizable:
        if result.policy is None:
            return SynthOutcome("limit", None, None, stats, (),
                                "exact engine: the game is realizable but no policy was extracted")
        return SynthOutcome("realizable", result.policy, "exact", stats)
    return SynthOutcome("unrealizable", None, "exact", stats, _explanation(game, result), solved=result)


def _explanation(game: Game, result: exact.ExactResult) -> tuple[str, ...]:
    from tmpdsl.synth import exact

    return tuple(exact.explain(game, result))


def _run_cegis(game: Game, generalize: bool, budget: float | None, progress: Progress | None,
               stats: dict[str, object]) -> SynthOutcome | None:
    """CEGIS's decision, or None when it gave up within its budget (a GR(1) game: the
    recurrence search, `cegis.gr1`, which `_synthesize_gr1` has checked it takes)."""
    from tmpdsl.synth import cegis

    def report(info: dict[str, object]) -> None:
        if progress is not None:
            case, cases = info.get("case"), info.get("cases")
            progress("cegis", f"case {case}/{cases}, iterations",
                     int(info.get("iterations", 0)), None)  # type: ignore[call-overload]

    t0 = time.monotonic()
    at = None if budget is None else time.monotonic() + budget
    run = cegis.gr1.synthesize_gr1 if game.is_gr1 else cegis.synthesize
    result = run(game, generalize=generalize, deadline=at,
                 progress=report if progress is not None else None)
    stats["cegis_s"] = time.monotonic() - t0
    stats["cegis"] = dict(result.stats)
    stats["iterations"] = result.iterations
    stats["counterexamples"] = result.counterexamples
    if result.status == "realizable" and result.policy is not None:
        if isinstance(result.policy, MemoryPolicy):
            stats["memory_modes"] = len(result.policy.modes)
            stats["winning"] = result.policy.region_size
        return SynthOutcome("realizable", result.policy, "cegis", stats)
    stats["cegis_gave_up"] = result.reason
    return None


def _run_ranked(game: Game, deadline: _Deadline, stats: dict[str, object],
                gr1: bool = False, vectorizer: Vectorizer | None = None) -> SynthOutcome | None:
    """The ranked engine's decision (`gr1`: on a GR(1) game), or None when it gave up."""
    from tmpdsl.synth import ranked

    t0 = time.monotonic()
    if gr1:
        result = ranked.synthesize_gr1(game, deadline=deadline.at)
    else:
        result = ranked.synthesize(game, deadline=deadline.at, vectorizer=vectorizer)
    stats["ranked_s"] = time.monotonic() - t0
    stats["ranked"] = dict(result.stats)
    if result.status == "realizable" and result.policy is not None:
        return SynthOutcome("realizable", result.policy, "ranked", stats)
    stats["ranked_gave_up"] = result.reason
    return None


def _run_symbolic(game: Game, deadline: _Deadline, progress: Progress | None,
                  stats: dict[str, object], vectorizer: Vectorizer | None = None) -> SynthOutcome:
    """The symbolic engine's decision (complete: realizable or unrealizable), or a limit."""
    from tmpdsl.synth import symbolic

    t0 = time.monotonic()
    try:
        result = symbolic.solve(game, deadline=deadline.at,
                                progress=_engine_progress(progress, "symbolic"),
                                vectorizer=vectorizer)
    except symbolic.LimitExceeded as e:
        stats["symbolic_s"] = time.monotonic() - t0
        return SynthOutcome("limit", None, None, stats, (), f"symbolic engine: {e}")
    stats["symbolic"] = dict(result.stats)
    stats["iterations"] = result.iterations
    if not result.realizable:
        lines = tuple(symbolic.explain(game, result))
        stats["symbolic_s"] = time.monotonic() - t0
        return SynthOutcome("unrealizable", None, "symbolic", stats, lines, solved=result)
    policy = symbolic.extract_policy(result)
    stats["symbolic_s"] = time.monotonic() - t0
    stats["winning"] = policy.region_size
    return SynthOutcome("realizable", policy, "symbolic", stats)


def _gr1_engine(engine: Literal["exact", "symbolic"]
                ) -> tuple[Callable[..., Any], Callable[..., list[str]], Callable[..., MemoryPolicy]]:
    """A complete GR(1) engine's (solve, explain, extract); each has its own result type."""
    if engine == "symbolic":
        from tmpdsl.synth.symbolic import gr1, gr1_trees

        return gr1.solve_gr1, gr1_trees.explain_gr1, gr1_trees.extract_memory_policy
    from tmpdsl.synth.exact import gr1 as exact_gr1
    from tmpdsl.synth.exact import gr1_policy

    return exact_gr1.solve_gr1, exact_gr1.explain_gr1, gr1_policy.memory_policy


def _run_complete_gr1(game: Game, engine: Literal["exact", "symbolic"], deadline: _Deadline,
                      stats: dict[str, object], vectorizer: Vectorizer | None = None) -> SynthOutcome:
    """A complete engine's GR(1) decision (exact or symbolic), with a policy with memory.
    `vectorizer` (the game's evaluator, if made already) serves the symbolic engine."""
    solve, explain, extract = _gr1_engine(engine)
    t0 = time.monotonic()
    try:
        shared = {"vectorizer": vectorizer} if engine == "symbolic" else {}
        result = solve(game, deadline=deadline.at, **shared)
    except LimitExceeded as e:
        stats[f"{engine}_s"] = time.monotonic() - t0
        return SynthOutcome("limit", None, None, stats, (), f"{engine} engine: {e}")
    stats[engine] = dict(result.stats)
    if not result.realizable:
        stats[f"{engine}_s"] = time.monotonic() - t0
        return SynthOutcome("unrealizable", None, engine, stats, tuple(explain(game, result)))
    policy = extract(game, result)
    stats[f"{engine}_s"] = time.monotonic() - t0
    stats["winning"] = policy.region_size
    stats["memory_modes"] = len(policy.modes)
    return SynthOutcome("realizable", policy, engine, stats)


# Below this many states `auto` decides a GR(1) game with the exact engine (its nested
# fixpoint and per-mode trees answer in well under a second on the random games of a few
# thousand states); above, the symbolic engine is faster (patrol N = 4, 46,592 states, CPU:
# exact 0.1 s solve + 1.7 s trees, symbolic 0.2 s solve). The ranked engine is not tried
# first on GR(1): it saves a quarter where it proves the spec (patrol N = 10: 1.4 s against
# the symbolic engine's 1.9 s, CPU) and costs double where it gives up (kitchen_fair N = 10:
# 3.3 s lost before the symbolic engine's 3.0 s).
AUTO_EXACT_GR1_STATES = 20_000



def _synthesize_gr1(game: Game, engine: EngineChoice, deadline: _Deadline,
                    progress: Progress | None, stats: dict[str, object],
                    generalize: bool = True, vectorizer: Vectorizer | None = None) -> SynthOutcome:
    """GR(1) games: the exact, symbolic and ranked engines decide them (ranked: or give
    up); `auto` runs the exact engine on small games, else the symbolic one."""
    if engine == "exact":
        return _run_complete_gr1(game, "exact", deadline, stats)
    if engine == "ranked":
        return _run_ranked(game, deadline, stats, gr1=True, vectorizer=vectorizer) or SynthOutcome(
            "limit", None, None, stats, (),
            f"the ranked engine gave up ({stats.get('ranked_gave_up')}); it cannot prove a "
            "spec unrealizable: try --engine symbolic or --engine exact")
    if engine == "auto" and game.state_count <= AUTO_EXACT_GR1_STATES:
        stats["auto"] = "exact (small GR(1) game)"
        return _run_complete_gr1(game, "exact", deadline, stats)
    if engine in ("auto", "symbolic"):
        if engine == "auto":
            stats["auto"] = "symbolic (GR(1))"
        return _run_complete_gr1(game, "symbolic", deadline, stats, vectorizer)
    # CEGIS: recurrence goals on the robot (a policy per goal mode, docs/cegis.md); what it
    # does not take is a clean refusal naming the construct and its place, exit 4.
    from tmpdsl.synth import cegis

    refused = cegis.gr1.refusal(game)
    if refused is not None:
        return SynthOutcome("limit", None, None, stats, (), refused)
    return _run_cegis(game, generalize, deadline.remaining(), progress, stats) or _cegis_gave_up(stats)


def _cegis_gave_up(stats: dict[str, object]) -> SynthOutcome:
    return SynthOutcome(
        "limit", None, None, stats, (),
        f"CEGIS gave up ({stats.get('cegis_gave_up')}); it cannot prove a spec "
        "unrealizable: try --engine symbolic or --engine exact")


def _exact_fits(game: Game) -> bool:
    from tmpdsl.synth import exact

    return exact.estimate_bytes(game) <= int(0.8 * exact.available_memory())


def synthesize(game: Game, *, engine: EngineChoice = "auto", generalize: bool = True,
               timeout: float | None = None, progress: Progress | None = None,
               vectorizer: Vectorizer | None = None) -> SynthOutcome:
    """Decide the game and, when it is realizable, return a winning policy.

    `timeout` (seconds) bounds the whole call: past it the outcome is "limit". CEGIS's
    "gave up" is never turned into "unrealizable": only the exact engine says that.
    `vectorizer`: the game's evaluator when an earlier stage made one (the vacuity check):
    the ranked and symbolic engines read its tables instead of evaluating them again."""
    deadline = _Deadline(timeout)
    stats: dict[str, object] = {"states": game.state_count}
    t0 = time.monotonic()

    def done(outcome: SynthOutcome) -> SynthOutcome:
        outcome.stats["synth_s"] = time.monotonic() - t0
        return outcome

    if game.is_gr1:
        # Several goals, recurrence or fairness: the reach engines below would read the
        # objective as its reach goals' conjunction, wrongly; only GR(1) engines see it.
        return done(_synthesize_gr1(game, engine, deadline, progress, stats, generalize,
                                    vectorizer))

    if engine == "exact":
        return done(_run_exact(game, deadline, progress, stats))
    if engine == "cegis":
        outcome = _run_cegis(game, generalize, deadline.remaining(), progress, stats)
        return done(outcome or _cegis_gave_up(stats))

    if engine == "symbolic":
        return done(_run_symbolic(game, deadline, progress, stats, vectorizer))
    if engine == "ranked":
        outcome = _run_ranked(game, deadline, stats, vectorizer=vectorizer)
        if outcome is not None:
            return done(outcome)
        return done(SynthOutcome(
            "limit", None, None, stats, (),
            f"the ranked engine gave up ({stats.get('ranked_gave_up')}); it cannot prove a "
            "spec unrealizable: try --engine symbolic or --engine exact"))

    # auto: the ranked engine first. It is one backward pass, sound, and answers in well
    # under a second wherever the game has its shape (per-agent requirements, moving agents);
    # when it gives up, the engines below decide. It and the symbolic engine share one
    # evaluator, so the guards' tables (the agents' body checks) are computed once.
    if vectorizer is None:
        from tmpdsl.game.vectorize import Vectorizer

        vectorizer = Vectorizer(game)
    outcome = _run_ranked(game, deadline, stats, vectorizer=vectorizer)
    if outcome is not None:
        stats["auto"] = "ranked"
        return done(outcome)
    if game.state_count <= AUTO_EXACT_STATES and _exact_fits(game):
        stats["auto"] = "exact (small game)"
        return done(_run_exact(game, deadline, progress, stats))
    # Larger games: the symbolic engine, complete, whose cost follows the game's structure
    # (robot moves, agents one at a time) rather than its state count.
    stats["auto"] = "symbolic"
    return done(_run_symbolic(game, deadline, progress, stats, vectorizer))


__all__ = ["AUTO_EXACT_GR1_STATES", "AUTO_EXACT_STATES", "SynthOutcome", "synthesize"]
