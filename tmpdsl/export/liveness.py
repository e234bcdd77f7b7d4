"""GR(1) objectives as GR(1) games for omega: several goals, recurrence, fairness (issue #14).

The reach-once encoding of `tmpdsl.export.to_gr1_moore` (a `won` latch, one `[]<>` goal)
covers a game with one `eventually` goal. A game whose `Game.objective()` is GR(1) is
written here with the same builder (same variables, tabulated atoms, robot and agent
moves, Moore semantics, qinit = \\A \\E), plus:

- one system flag `fl_i` per reach goal: `fl_i` = "goal i held in an earlier state",
  `fl_i' = fl_i \\/ R_i`; goal i has held by the current state when `fl_i \\/ R_i`;
- finite plays (no recurrence, no fairness): the `won` latch of every flag, as for one goal;
- infinite plays: every state satisfies the requirements and the robot takes an enabled
  move (sys_trans); system liveness `[]<> G_j` per recurrence goal and `[]<> (every flag)`
  when there are reach goals; environment liveness `[]<> A_j` per fairness assumption
  (omega's `<>[] ~A_j` persistence disjuncts).

`omega_automaton` builds the omega automaton in process; `export_slugs_gr1` writes the
Mealy version (the reach export's `nx_*` commitment one round ahead) in structured slugs,
one `[SYS_LIVENESS]` line per system goal and one `[ENV_LIVENESS]` line per assumption.
Tests cross-check both against the reference `semantics.solve_gr1`. `tmpc export` never
sees a GR(1) spec yet (the checker refuses them), and the standalone omega module is not
written for them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tmpdsl.export import (
    GR1,
    And,
    Eq,
    Formula,
    FormulaBuilder,
    Range,
    Shift,
    Slot,
    Var,
    VarRef,
    and_,
    formula_dag,
    not_,
    omega_leaf,
    or_,
    slugs_comment,
    slugs_formula,
)
from tmpdsl.game.game import Game


@dataclass(frozen=True)
class Gr1Objective:
    """A GR(1) game: `base` (its `goal` unused) with system and environment liveness."""

    base: GR1
    sys_liveness: tuple[Formula, ...]  # []<> each
    env_liveness: tuple[Formula, ...]  # []<> each (assumptions)


def to_gr1_objective(game: Game) -> Gr1Objective:
    objective = game.objective()
    b = FormulaBuilder(game)
    safe = b.expr_pred(game.safety, b.cur, "cur")
    reach = [b.expr_pred(g.body, b.cur, "cur") for g in objective.reach]
    flags = [VarRef(f"fl_{i}") for i in range(len(reach))]
    met = [or_(Eq(f, 1), r) for f, r in zip(flags, reach)]
    flag_next = [or_(and_(m, Eq(VarRef(f.name, True), 1)),
                     and_(not_(m), Eq(VarRef(f.name, True), 0))) for f, m in zip(flags, met)]
    sys_dom = [Range(VarRef(b.names[c], True), 0, b.sizes[c] - 1) for c in b.sys_comps]
    sys_dom += [Range(VarRef(sh, True), 0, b.sizes[c]) for c, sh in b.shadow.items()]
    sys_dom += [Range(VarRef(f.name, True), 0, 1) for f in flags]
    moves = b.robot_moves(b.cur, "cur", lambda c: VarRef(b.names[c], True),
                          lambda c: VarRef(b.shadow[c], True))
    env_trans = b.env_moves(b.cur, "cur", b.nxt, lambda c: VarRef(b.shadow[c], True),
                            b.nxt, "nxt")
    start = b.robot_start()
    init = [*[Eq(VarRef(b.names[c]), v) for c, v in start.items()],
            *[Eq(VarRef(sh), b.sizes[c]) for c, sh in b.shadow.items()],
            *[Eq(f, 0) for f in flags]]
    vars_ = b.base_vars() + [Var(f.name, 2, "sys", f"1: goal {g.name} held in an earlier state")
                             for f, g in zip(flags, objective.reach)]
    if not objective.infinite:
        won, won_n = VarRef("won"), VarRef("won", True)
        done = or_(Eq(won, 1), and_(*met, safe))
        sys_trans = and_(*sys_dom, or_(and_(done, Eq(won_n, 1)),
                                       and_(not_(done), safe, Eq(won_n, 0), moves, *flag_next)))
        vars_.append(Var("won", 2, "sys", "1: every goal has held, every state satisfying "
                                          "every requirement"))
        base = GR1(game.spec_name, tuple(vars_), b.env_init(), and_(*init, Eq(won, 0)),
                   env_trans, sys_trans, done, moore=True)
        return Gr1Objective(base, (done,), ())
    sys_trans = and_(*sys_dom, safe, moves, *flag_next)
    goals = [b.expr_pred(g.body, b.cur, "cur") for g in objective.recurrence]
    if reach:
        goals.append(and_(*met))
    fairness = tuple(b.expr_pred(a.body, b.cur, "cur") for a in objective.fairness)
    base = GR1(game.spec_name, tuple(vars_), b.env_init(), and_(*init), env_trans, sys_trans,
               goals[0], moore=True)
    return Gr1Objective(base, tuple(goals), fairness)


def omega_automaton(objective: Gr1Objective) -> Any:
    """The omega `temporal.Automaton` of the game (moore, plus_one, qinit = \\A \\E)."""
    from omega.symbolic import temporal as trl  # omega is optional

    g = objective.base
    roots = [g.env_init, g.sys_init, g.env_trans, g.sys_trans,
             *objective.sys_liveness, *objective.env_liveness]
    nodes, ids = formula_dag(roots)
    aut = trl.Automaton()
    aut.declare_variables(**{v.name: (0, max(1, v.size - 1)) for v in g.vars})
    aut.varlist.update(env=[v.name for v in g.vars if v.owner == "env"],
                       sys=[v.name for v in g.vars if v.owner == "sys"])
    bdds: list[Any] = []
    for node in nodes:
        kind = node[0]
        if kind == "leaf":
            u = aut.add_expr(omega_leaf(node[1]))
        elif kind in ("and", "or"):
            u = aut.true if kind == "and" else aut.false
            for i in node[1]:
                u = (u & bdds[i]) if kind == "and" else (u | bdds[i])
        elif kind == "not":
            u = ~bdds[node[1]]
        else:
            u = aut.true if node[1] else aut.false
        bdds.append(u)
    aut.init["env"], aut.init["sys"], aut.action["env"], aut.action["sys"] = (
        bdds[i] for i in ids[:4])
    n_sys = len(objective.sys_liveness)
    aut.win["[]<>"] = [bdds[i] for i in ids[4:4 + n_sys]]
    aut.win["<>[]"] = [~bdds[i] for i in ids[4 + n_sys:]] or [aut.false]
    aut.moore = True
    aut.plus_one = True
    aut.qinit = "\\A \\E"
    return aut


def omega_realizable(game: Game) -> bool:
    """Solve the game's GR(1) objective with omega."""
    import contextlib
    import io

    from omega.games import gr1

    aut = omega_automaton(to_gr1_objective(game))
    z, _, _ = gr1.solve_streett_game(aut)
    with contextlib.redirect_stdout(io.StringIO()):
        return bool(gr1.is_realizable(z, aut))


def to_gr1_objective_mealy(game: Game) -> Gr1Objective:
    """The objective as a Mealy GR(1) game (slugs' semantics), the robot committing its next
    half one round ahead in `nx_*` outputs as in `tmpdsl.export.to_gr1_mealy`."""
    objective = game.objective()
    b = FormulaBuilder(game)
    committed = {c: f"nx_{b.names[c]}" for c in b.sys_comps}
    committed.update({c: f"nx_{sh}" for c, sh in b.shadow.items()})
    sh_commit = {c: f"nx_{sh}" for c, sh in b.shadow.items()}

    def commit(view: Callable[[int], Slot], vkey: object, primed: bool) -> Formula:
        return b.robot_moves(view, vkey, lambda c: VarRef(committed[c], primed),
                             lambda c: VarRef(sh_commit[c], primed))

    start = b.robot_start()

    def init_view(c: int) -> Slot:
        return VarRef(b.names[c]) if c in b.env_comps else start.get(c, 0)

    flags = [VarRef(f"fl_{i}") for i in range(len(objective.reach))]
    reach_cur = [b.expr_pred(g.body, b.cur, "cur") for g in objective.reach]
    reach_nxt = [b.expr_pred(g.body, b.nxt, "nxt") for g in objective.reach]
    reach_0 = [b.expr_pred(g.body, init_view, "init") for g in objective.reach]
    met_cur = [or_(Eq(f, 1), r) for f, r in zip(flags, reach_cur)]
    flag_next = [or_(and_(m, Eq(VarRef(f.name, True), 1)),
                     and_(not_(m), Eq(VarRef(f.name, True), 0))) for f, m in zip(flags, met_cur)]
    met_nxt = [or_(Eq(VarRef(f.name, True), 1), r) for f, r in zip(flags, reach_nxt)]
    safe_n = b.expr_pred(game.safety, b.nxt, "nxt")
    safe_0 = b.expr_pred(game.safety, init_view, "init")
    doms: list[Formula] = []
    for c in b.sys_comps:
        doms.append(Range(VarRef(b.names[c], True), 0, b.sizes[c] - 1))
        doms.append(Range(VarRef(committed[c], True), 0, b.sizes[c] - 1))
    for c, sh in b.shadow.items():
        doms.append(Range(VarRef(sh, True), 0, b.sizes[c]))
        doms.append(Range(VarRef(sh_commit[c], True), 0, b.sizes[c]))
    take = [Shift(VarRef(b.names[c], True), VarRef(committed[c]), 0) for c in b.sys_comps]
    take += [Shift(VarRef(sh, True), VarRef(sh_commit[c]), 0) for c, sh in b.shadow.items()]
    init_doms = [Range(VarRef(committed[c]), 0, b.sizes[c] - 1) for c in b.sys_comps]
    init_doms += [Range(VarRef(sh_commit[c]), 0, b.sizes[c]) for c in b.shadow]
    start_eqs: list[Formula] = [*[Eq(VarRef(b.names[c]), v) for c, v in start.items()],
                 *[Eq(VarRef(sh), b.sizes[c]) for c, sh in b.shadow.items()], *init_doms,
                 *[Eq(f, 0) for f in flags]]

    def robot_next(c: int) -> Slot:
        return VarRef(committed[c])

    env_trans = b.env_moves(b.cur, "cur", robot_next, lambda c: VarRef(sh_commit[c]),
                            b.nxt, "nxt-committed")
    vars_ = b.base_vars()
    for c in b.sys_comps:
        vars_.append(Var(committed[c], b.sizes[c], "sys",
                         f"the robot's committed next value of {game.components[c].name}"))
    for c, sh in b.shadow.items():
        vars_.append(Var(sh_commit[c], b.sizes[c] + 1, "sys", f"committed next {sh}"))
    vars_ += [Var(f.name, 2, "sys", f"1: goal {g.name} held in an earlier state")
              for f, g in zip(flags, objective.reach)]
    if not objective.infinite:
        won, won_n = VarRef("won"), VarRef("won", True)
        reached_n = and_(*met_nxt, safe_n)
        playing = and_(*take, *flag_next,
                       or_(and_(reached_n, Eq(won_n, 1)),
                           and_(not_(reached_n), Eq(won_n, 0), safe_n,
                                commit(b.nxt, "nxt", True))))
        sys_trans = and_(*doms, *(Range(VarRef(f.name, True), 0, 1) for f in flags),
                         or_(and_(Eq(won, 1), Eq(won_n, 1)), and_(Eq(won, 0), playing)))
        reached_0 = and_(*reach_0, safe_0)
        sys_init = and_(*start_eqs, or_(and_(reached_0, Eq(won, 1)),
                                        and_(not_(reached_0), Eq(won, 0), safe_0,
                                             commit(init_view, "init", False))))
        vars_.append(Var("won", 2, "sys", "1: every goal has held, every state satisfying "
                                          "every requirement"))
        base = GR1(game.spec_name, tuple(vars_), b.env_init(), sys_init, env_trans, sys_trans,
                   Eq(won, 1), moore=False)
        return Gr1Objective(base, (Eq(won, 1),), ())
    sys_trans = and_(*doms, *(Range(VarRef(f.name, True), 0, 1) for f in flags), *take,
                     *flag_next, safe_n, commit(b.nxt, "nxt", True))
    sys_init = and_(*start_eqs, safe_0, commit(init_view, "init", False))
    goals = [b.expr_pred(g.body, b.cur, "cur") for g in objective.recurrence]
    if flags:
        goals.append(and_(*met_cur))
    fairness = tuple(b.expr_pred(a.body, b.cur, "cur") for a in objective.fairness)
    base = GR1(game.spec_name, tuple(vars_), b.env_init(), sys_init, env_trans, sys_trans,
               goals[0], moore=False)
    return Gr1Objective(base, tuple(goals), fairness)


def export_slugs_gr1(game: Game) -> str:
    """The objective in structured slugs: ENV_INIT, SYS_INIT, ENV_TRANS, SYS_TRANS (one
    conjunct a line), one SYS_LIVENESS line per system goal and one ENV_LIVENESS line per
    fairness assumption (each line one GR(1) liveness condition)."""
    g = to_gr1_objective_mealy(game)
    memo: dict[Formula, str] = {}
    out = [(f"# The game `{slugs_comment(game.spec_name)}` exported by tmpc (structured "
            "slugs, GR(1): several goals, recurrence, fairness). Variables:")]
    out += [f"#   {v.name} ({'input' if v.owner == 'env' else 'output'}, 0...{v.size - 1}): "
            f"{slugs_comment(v.comment)}" for v in g.base.vars]

    def declare(owner: str) -> list[str]:
        return [f"{v.name}:0...{max(1, v.size - 1)}" for v in g.base.vars if v.owner == owner]

    out += ["", "[INPUT]", *declare("env"), "", "[OUTPUT]", *declare("sys")]
    for title, f in (("[ENV_INIT]", g.base.env_init), ("[SYS_INIT]", g.base.sys_init),
                     ("[ENV_TRANS]", g.base.env_trans), ("[SYS_TRANS]", g.base.sys_trans)):
        out += ["", title, *(slugs_formula(item, memo) for item in (f.items if isinstance(f, And) else (f,)))]
    if g.env_liveness:
        out += ["", "[ENV_LIVENESS]", *(slugs_formula(f, memo) for f in g.env_liveness)]
    out += ["", "[SYS_LIVENESS]", *(slugs_formula(f, memo) for f in g.sys_liveness)]
    return "\n".join(out) + "\n"
