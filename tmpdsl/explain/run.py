"""`tmpc explain`'s pipeline (Source -> Explanation): check, graph, lower, cheap causes, the
engine's verdict, then (unrealizable only) the core, the trap and the repairs, within a time
budget shared by the engine calls. Never prints."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from tmpdsl import errors
from tmpdsl.explain.causes import Cause, cheap_causes, goal_places_anywhere
from tmpdsl.explain.core import Core, minimal_core
from tmpdsl.explain.fairness import FairnessRepair, fairness_repairs
from tmpdsl.explain.initial import Initial, initial_analysis, initial_grid
from tmpdsl.explain.lasso import Lasso, check_lasso, counter_lasso, lasso_trap, with_agents
from tmpdsl.explain.repair import Repair, repairs
from tmpdsl.explain.trap import Trap, losing_play
from tmpdsl.explain.variants import Oracle, Statement, candidates
from tmpdsl.limits import LimitExceeded
from tmpdsl.source import Diagnostic, Source

if TYPE_CHECKING:
    from tmpdsl import model
    from tmpdsl.game.game import Game, State
    from tmpdsl.motion.graph import PlacementGraph
    from tmpdsl.synth.exact import ExactResult
    from tmpdsl.synth.symbolic.gr1 import Gr1Result
    from tmpdsl.synth.symbolic.gr1_counter import SafeMoves
    from tmpdsl.synth.symbolic.solve import SymbolicResult

# Vacuity kinds that make the engine's verdict meaningless: explain stops at them.
VACUOUS = ("no_initial_state", "environment_cornered", "goal_unsatisfiable", "fairness_unsatisfiable")
PARTS = ("causes", "core", "trap", "repair")


@dataclass
class Explanation:
    status: str  # "spec_error" | "vacuous" | "realizable" | "unrealizable" | "limit"
    diagnostics: list[Diagnostic] = field(default_factory=list)
    causes: list[Cause] = field(default_factory=list)
    core: Core | None = None
    trap: Trap | None = None
    repairs: list[Repair] = field(default_factory=list)
    initial: Initial | None = None
    fairness: list[FairnessRepair] = field(default_factory=list)
    fairness_tried: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    message: str = ""
    game: Game | None = None  # the lowered game, its placement graph and checked model (for --render)
    graph: PlacementGraph | None = None
    model: model.Spec | None = None

    def core_diagnostics(self) -> list[Diagnostic]:
        """A note at each core member (E0510) and an error at each cheap cause (E0509)."""
        out = []
        for c in self.causes:
            if c.kind in ("disconnected", "energy", "outline", "robot_requirements", "goal_unreachable",
                          "no_cycle"):
                for _label, span in c.spans[:1]:
                    out.append(Diagnostic("error", errors.UNREALIZABLE_CAUSE, c.message, span))
        if self.core is not None:
            for m in self.core.members:
                out.append(Diagnostic("note", errors.UNREALIZABLE_CORE,
                                      f"part of the unrealizable core: {m.label}", m.span))
        if self.initial is not None and self.initial.restrictable:
            for name, span, _ in self.initial.assumptions:
                out.append(Diagnostic("note", errors.UNREALIZABLE_CORE,
                                      f"restrict `initially` here: {self.initial.text}", span))
        return out


def _robot_or_goal(decl: object) -> tuple[str, str]:
    from tmpdsl.syntax import ast

    if isinstance(decl, ast.RobotDecl):
        return "robot", decl.name.ident
    if isinstance(decl, ast.GoalDecl):
        return "goal", decl.name.ident
    return "", ""


def _solve(game: Game, deadline: float | None) -> ExactResult | SymbolicResult | Gr1Result:
    """The complete engines' answer with ranks: exact where it fits, else symbolic; GR(1)
    games: the symbolic GR(1) engine."""
    from tmpdsl.synth import exact, symbolic
    from tmpdsl.synth.symbolic.gr1 import solve_gr1

    if game.is_gr1:
        return solve_gr1(game, deadline=deadline)
    if not _symbolic_reach(game):
        return exact.solve(game, deadline=deadline, extract=False)
    return symbolic.solve(game, deadline=deadline, early_exit=False)


def _symbolic_reach(game: Game) -> bool:
    """Whether `_solve` decides `game` with the symbolic reach engine (a reach game too large
    for the exact one)."""
    from tmpdsl.synth import AUTO_EXACT_STATES, exact

    return not game.is_gr1 and not (game.state_count <= AUTO_EXACT_STATES
                                    and exact.estimate_bytes(game) <= 0.8 * exact.available_memory())


def _wins(result: ExactResult | SymbolicResult | Gr1Result) -> Callable[[State], bool]:
    from tmpdsl.synth.symbolic.gr1 import Gr1Result

    if isinstance(result, Gr1Result):
        return result.wins
    rank = result.rank
    return lambda s: rank(s) is not None


def _counter_lasso(game: Game, result: ExactResult | SymbolicResult | Gr1Result, start: State,
                   deadline: float | None, out: Explanation
                   ) -> tuple[Lasso | None, Callable[[State], frozenset[int]] | None]:
    """The environment's winning play from `start` (GR(1) games: the trap; reach games: the
    cycle the fairness candidates are read from), replayed on the game's rules, and the
    robot's moves that keep it safe forever (the reach trap's best effort). None when it
    could not be made in time, or (never expected) when the replay refutes it."""
    from tmpdsl.synth.symbolic.gr1 import Gr1Result, solve_gr1
    from tmpdsl.synth.symbolic.gr1_counter import Gr1Counter

    try:
        gr1 = result if isinstance(result, Gr1Result) else solve_gr1(game, deadline=deadline)
        if gr1.realizable:
            return None, None
        counter = Gr1Counter(game, gr1, deadline=deadline)
        lasso = counter_lasso(game, counter, start)
    except LimitExceeded:
        return None, None
    problems = check_lasso(game, lasso)
    if problems:
        out.message = "the environment's play failed its replay: " + "; ".join(problems)
        return None, counter.safe_moves
    return lasso, counter.safe_moves


def _safe_moves(game: Game, result: ExactResult | SymbolicResult | Gr1Result) -> SafeMoves | None:
    """The robot's moves after which it can stay safe forever, on the solve's own symbolic
    game where it has one (the same sets `Gr1Counter.safe_moves` gives); None when its
    symbolic game could not be built in time."""
    from tmpdsl.synth.symbolic.gr1_counter import SafeMoves
    from tmpdsl.synth.symbolic.solve import SymbolicResult
    from tmpdsl.synth.symbolic.transitions import build

    try:
        return SafeMoves(result.game if isinstance(result, SymbolicResult) else build(game))
    except LimitExceeded:
        return None


def explain_source(source: Source, overrides: list[tuple[str, str]] | None = None, *,
                   budget: float | None = 30.0, parts: tuple[str, ...] = PARTS,
                   cancel: threading.Event | None = None, max_states: int | None = None,
                   lowered: tuple[model.Spec, PlacementGraph, Game] | None = None,
                   solved: object = None, causes: list[Cause] | None = None) -> Explanation:
    """`parts`: which of causes, core, trap, repair to compute (the causes always are).
    `cancel` stops the engine calls at the next one; `max_states` skips larger games.
    `lowered`: the checked model, placement graph and game a compile of the same source and
    overrides already made (the compile's short form), used instead of building them again;
    `solved`: that compile's symbolic or exact solve of the game (an unrealizable fixpoint
    run to the end, so the same region `_solve` would compute), used where `_solve` would
    run that engine.
    `causes`: the cheap causes, already known (the compile's short form: its vacuity check
    raised no error, so none of its codes is a cause, and it ran `goal_causes` itself);
    with `lowered`, and without core or repairs, the spec is then not checked again (the
    trap needs neither its diagnostics nor its tree; nor is `initial` analysed)."""
    from tmpdsl.driver import check_source
    from tmpdsl.game.lower import lower
    from tmpdsl.motion.roadmap import build_placement_graph
    from tmpdsl.source import CompileError
    from tmpdsl.synth import exact, symbolic
    from tmpdsl.synth.exact import ExactResult
    from tmpdsl.synth.symbolic.gr1 import Gr1Result
    from tmpdsl.synth.symbolic.solve import SymbolicResult

    overrides = list(overrides or [])
    t0 = time.monotonic()
    deadline = None if budget is None else t0 + budget
    out = Explanation("spec_error")
    tree = None
    if lowered is None or causes is None or {"core", "repair"} & set(parts):
        checked = check_source(source, overrides)
        out.diagnostics = list(checked.diagnostics)
        if checked.model is None or checked.tree is None:
            return out
        spec, tree = checked.model, checked.tree
    if lowered is not None:
        spec, graph, game = lowered
    else:
        try:
            graph = build_placement_graph(spec)
            game = lower(spec, graph)
        except CompileError as e:
            out.diagnostics += list(e.diagnostics)
            return out
    out.game, out.graph, out.model = game, graph, spec
    if max_states is not None and game.state_count > max_states:
        out.status, out.message = "limit", f"{game.state_count:,} states: not explained here"
        return out
    out.timings["front"] = time.monotonic() - t0

    t = time.monotonic()
    if causes is None:
        causes, vac = cheap_causes(game, source)
        out.diagnostics += vac
    out.causes = list(causes)
    out.timings["causes"] = time.monotonic() - t
    if any(c.kind in VACUOUS for c in causes):
        out.status = "vacuous"
        return out
    if not set(parts) - {"causes"} or (cancel is not None and cancel.is_set()):
        out.status = "unrealizable" if any(c.kind not in VACUOUS for c in causes) else "unknown"
        return out

    t = time.monotonic()
    try:
        result: ExactResult | SymbolicResult | Gr1Result
        if lowered is not None and isinstance(solved, SymbolicResult) and _symbolic_reach(game):
            result = solved
        elif lowered is not None and isinstance(solved, ExactResult) and not game.is_gr1 \
                and not _symbolic_reach(game):  # the exact engine's fixpoint, as `_solve` runs it
            result = solved
        else:
            result = _solve(game, deadline)
    except (exact.LimitExceeded, symbolic.LimitExceeded, LimitExceeded) as e:
        out.status, out.message = "limit", str(e)
        return out
    out.timings["solve"] = time.monotonic() - t
    if result.realizable:
        out.status = "realizable"
        return out
    out.status = "unrealizable"

    oracle, statements, everything = None, [], frozenset[int]()
    if tree is not None:  # not the trap alone: the core and the repairs ask variants
        statements = candidates(tree)
        oracle = Oracle(source, tree, overrides, statements, deadline, cancel)
        oracle.share_graph(spec, graph)
        everything = frozenset(range(len(statements)))
        oracle.cache[(everything, ())] = "unrealizable"  # decided above
        oracle.max_states = max(16 * game.state_count, 100_000)  # a repair may not blow the game up
    if result.losing_initial is not None and tree is not None:
        t = time.monotonic()
        grid = initial_grid(game, _wins(result), result.rank_array() if isinstance(result, ExactResult) else None)
        out.initial = initial_analysis(game, tree, result.losing_initial, grid)
        if grid is not None and oracle is not None:
            oracle.initial_verdict = grid.verdict  # type: ignore[assignment]
        out.timings["initial"] = time.monotonic() - t
    lasso: Lasso | None = None
    keeps_safe: Callable[[State], frozenset[int]] | None = None
    answered_safely: Callable[[State], frozenset[int]] | None = None
    if "repair" not in parts and "trap" in parts and not game.is_gr1 and result.losing_initial is not None:
        # a reach game's trap needs only the robot's safe moves (the lasso serves the
        # fairness repairs): a safety fixpoint on the symbolic game, no GR(1) counter solve
        t = time.monotonic()
        safe_moves = _safe_moves(game, result)
        if safe_moves is not None:
            keeps_safe, answered_safely = safe_moves, safe_moves.answered_safely
        out.timings["safe_moves"] = time.monotonic() - t
    elif ("trap" in parts or "repair" in parts) and result.losing_initial is not None:
        # before the core: the trap must not wait for the budget the core may use up
        t = time.monotonic()
        lasso, keeps_safe = _counter_lasso(game, result, result.losing_initial, deadline, out)
        out.timings["lasso"] = time.monotonic() - t
    if "core" in parts:
        assert oracle is not None  # the spec was checked: core and repairs need its tree
        t = time.monotonic()
        out.core = minimal_core(oracle)
        out.timings["core"] = time.monotonic() - t
    agents = ({m.name for m in out.core.members if m.kind == "agent"} if out.core is not None else set())
    if "trap" in parts and result.losing_initial is not None:
        t = time.monotonic()
        if game.is_gr1:
            if lasso is not None:
                out.trap = lasso_trap(game, lasso, agents or None, checked=True)
        else:
            assert not isinstance(result, Gr1Result)  # a reach game's ranks
            rank = result.rank
            goal_places = goal_places_anywhere(game)
            out.trap = losing_play(game, result.losing_initial, lambda s: rank(s) is None, goal_places,
                                   keeps_safe, answered_safely,
                                   result.enc.vec if isinstance(result, SymbolicResult) else None)
            if agents:
                out.trap = with_agents(out.trap, game, agents)
        out.timings["trap"] = time.monotonic() - t
    if "repair" in parts:
        assert oracle is not None and tree is not None
        if lasso is not None and lasso.ending == "lasso" and lasso.cycle_from is not None:
            # the environment's cycle breaks no fairness assumption: one that it would break
            t = time.monotonic()
            out.fairness, out.fairness_tried = fairness_repairs(oracle, game, lasso.states[lasso.cycle_from:-1])
            out.timings["fairness"] = time.monotonic() - t
        t = time.monotonic()
        members = out.core.members if out.core is not None else tuple(statements)
        if not members:  # the robot alone fails: its own numbers (a budget) and the goal's
            members = tuple(Statement(kind, name, d.span, i) for i, d in enumerate(tree.decls)
                            for kind, name in [_robot_or_goal(d)] if kind)
        if out.initial is not None and out.initial.restrictable:  # restricting `initially` helps
            members += tuple(Statement("assume", n, sp, i) for n, sp, i in out.initial.assumptions)
        out.repairs = repairs(oracle, tree, members, everything, dict(spec.params))
        out.timings["repair"] = time.monotonic() - t
    out.timings["engine_calls"] = float(oracle.calls) if oracle is not None else 0.0
    if oracle is not None and oracle.out_of_time():
        out.message = f"the time budget ({budget:g} s) ran out: the core or the repairs may be incomplete"
    return out
