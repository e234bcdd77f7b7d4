"""Variables and actions, shared by the robot and the agents: domains and initial values,
action signatures, `pre` conditions and effects (`x += e` becomes `x := x + e`; a real
assigned to an integer becomes `Floor`, rounded down).
"""

from __future__ import annotations

import math

from tmpdsl import errors, model
from tmpdsl.check.constants import const
from tmpdsl.check.exprs import Lowerer, Scope, is_number, type_name
from tmpdsl.check.state import AgentInfo, CheckState, a_kind, did_you_mean
from tmpdsl.exhaustive import assert_never
from tmpdsl.syntax import ast


def _type_names(state: CheckState) -> list[str]:
    return ["place", *state.named_enums]


MAX_STEPS = 100_000  # values of one stepped variable


def _stepped(state: CheckState, t: ast.RangeType, step_expr: ast.Expr) -> model.StepT | None:
    """`LO..HI step S`: a real variable on the grid LO, LO + S, ..., HI."""
    ev = const(state)
    lo, hi, step = ev.real(t.lo), ev.real(t.hi), ev.real(step_expr)
    if lo is None or hi is None or step is None:
        return None
    if step <= 0:
        state.diags.error(errors.BAD_RANGE, f"a step must be positive, not {step:g}", step_expr.span)
        return None
    if lo > hi:
        state.diags.error(errors.BAD_RANGE, f"the range {lo:g}..{hi:g} is empty", t.span)
        return None
    steps = round((hi - lo) / step)
    if steps + 1 > MAX_STEPS:
        state.diags.error(errors.BAD_RANGE, f"{lo:g}..{hi:g} step {step:g} has {steps + 1} values; "
                          f"at most {MAX_STEPS} are supported", t.span)
        return None
    if abs(model.step_value(lo, step, steps) - hi) > 1e-9 * max(1.0, abs(hi)):
        state.diags.error(errors.BAD_RANGE, f"{hi:g} is not {lo:g} plus a whole number of steps "
                          f"of {step:g}", t.hi.span)
        return None
    return model.StepT(float(lo), float(hi), float(step), steps + 1)


def _range(state: CheckState, t: ast.RangeType) -> model.IntT | None:
    ev = const(state)
    lo = ev.integer(t.lo, "a range bound")
    hi = ev.integer(t.hi, "a range bound")
    if lo is None or hi is None:
        return None
    if lo > hi:
        state.diags.error(errors.BAD_RANGE, f"the range {lo}..{hi} is empty", t.span)
        return None
    return model.IntT(lo, hi)


def _named(state: CheckState, t: ast.NamedType) -> model.EnumT | model.PlaceT | None:
    ident = t.name.ident
    if ident == "place":
        return model.PLACE
    enum = state.named_enums.get(ident)
    if enum is not None:
        return enum
    sym = state.symbols.get(ident)
    if sym is not None and sym.kind != "type":
        state.diags.error(errors.WRONG_KIND, f"'{ident}' is {a_kind(sym.kind)}, not a type",
                          t.name.span)
    elif sym is None:
        state.diags.error(errors.UNKNOWN_NAME,
                          f"unknown type '{ident}'{did_you_mean(ident, _type_names(state))}",
                          t.name.span)
    return None


def _inline_enum(state: CheckState, t: ast.EnumType) -> model.EnumT:
    values = tuple(dict.fromkeys(v.ident for v in t.values))
    return model.EnumT(None, values)


def var_domain(state: CheckState, t: ast.TypeExpr) -> model.Domain | None:
    match t:
        case ast.BoolType():
            return model.BOOL
        case ast.RangeType(step=step) if step is not None:
            return _stepped(state, t, step)
        case ast.RangeType():
            return _range(state, t)
        case ast.EnumType():
            return _inline_enum(state, t)
        case ast.NamedType():
            named = _named(state, t)
            if isinstance(named, model.PlaceT):
                state.diags.error(errors.TYPE_MISMATCH,
                                  "a variable cannot hold a place (the robot's place is `at`)",
                                  t.span)
                return None
            return named
        case _:
            assert_never(t)


def param_type(state: CheckState, t: ast.TypeExpr) -> model.PlaceT | model.EnumT | model.IntT | None:
    match t:
        case ast.BoolType():
            state.diags.error(errors.TYPE_MISMATCH,
                              "an action parameter is a place, an enum or a range LO..HI, "
                              "not bool", t.span)
            return None
        case ast.RangeType(step=step) if step is not None:
            state.diags.error(errors.TYPE_MISMATCH, "an action parameter's range takes no `step` "
                              "(a stepped range is for variables)", step.span)
            return None
        case ast.RangeType():
            return _range(state, t)
        case ast.EnumType():
            return _inline_enum(state, t)
        case ast.NamedType():
            return _named(state, t)
        case _:
            assert_never(t)


def check_var(state: CheckState, decl: ast.VarDecl) -> model.Var | None:
    """A variable's domain and its (required) constant initial value."""
    domain = var_domain(state, decl.type)
    name = decl.name.ident
    if decl.init is None:
        state.diags.error(errors.MISSING_MEMBER,
                          f"variable '{name}' needs an initial value: `var {name}: TYPE = INIT`",
                          decl.name.span)
        return None
    init = decl.init
    if domain is None:
        return None  # what the initial value must be is unknown
    value: bool | int | float | str | None
    if isinstance(domain, model.EnumT) and isinstance(init, ast.Name):
        if init.ident not in domain.values:
            state.diags.error(errors.TYPE_MISMATCH,
                              f"variable '{name}' is {type_name(domain)}; its initial value "
                              f"must be one of {', '.join(domain.values)}"
                              f"{did_you_mean(init.ident, domain.values)}", init.span)
            return None
        value = init.ident
    elif isinstance(init, ast.Bool):
        value = init.value
    elif isinstance(init, ast.Name) and init.ident in state.enum_of_value:
        value = init.ident
    else:
        value = const(state).value(init)
    if value is None:
        return None
    match domain:
        case model.BoolT():
            if not isinstance(value, bool):
                state.diags.error(errors.TYPE_MISMATCH,
                                  f"variable '{name}' is bool; its initial value must be true "
                                  "or false", init.span)
                return None
        case model.EnumT():
            if not isinstance(value, str) or value not in domain.values:
                state.diags.error(errors.TYPE_MISMATCH,
                                  f"variable '{name}' is {type_name(domain)}; its initial value "
                                  f"must be one of {', '.join(domain.values)}", init.span)
                return None
        case model.IntT():
            if isinstance(value, (bool, str)):
                state.diags.error(errors.TYPE_MISMATCH,
                                  f"variable '{name}' is {type_name(domain)}; its initial value "
                                  "must be a number", init.span)
                return None
            number = const(state).as_integer(value, init.span, "an initial value")
            if number is None:
                return None
            assert domain.lo is not None and domain.hi is not None
            if not domain.lo <= number <= domain.hi:
                state.diags.error(errors.BAD_RANGE,
                                  f"the initial value {number} of '{name}' is outside its range "
                                  f"{domain.lo}..{domain.hi}", init.span)
                return None
            value = number
        case model.StepT():
            if isinstance(value, (bool, str)):
                state.diags.error(errors.TYPE_MISMATCH,
                                  f"variable '{name}' is {type_name(domain)}; its initial value "
                                  "must be a number", init.span)
                return None
            k = round((float(value) - domain.lo) / domain.step)
            on_grid = model.step_value(domain.lo, domain.step, k)
            if not 0 <= k < domain.count or abs(on_grid - value) > 1e-9 * max(1.0, abs(value)):
                state.diags.error(errors.BAD_RANGE,
                                  f"the initial value {value:g} of '{name}' is not one of "
                                  f"{domain.lo:g}, {model.step_value(domain.lo, domain.step, 1):g}, "
                                  f"..., {domain.hi:g}", init.span)
                return None
            value = on_grid
    if isinstance(domain, model.EnumT):
        state.register_enum(domain)
    return model.Var(name, domain, value, decl.span)


def check_signature(state: CheckState, decl: ast.ActionDecl, agent: AgentInfo | None = None
                    ) -> tuple[model.ParamSpec, ...] | None:
    specs: list[model.ParamSpec] = []
    ok = True
    seen: set[str] = set()
    for p in decl.params:
        ident = p.name.ident
        sym = state.symbols.get(ident)
        if ident in seen:
            state.diags.error(errors.DUPLICATE_NAME,
                              f"action '{decl.name.ident}' has two parameters named '{ident}'",
                              p.name.span)
            ok = False
        elif agent is not None and ident in agent.var_decls:
            state.diags.error(errors.DUPLICATE_NAME,
                              f"parameter '{ident}' would hide variable '{ident}' of agent "
                              f"'{agent.name}'; choose another name", p.name.span)
            ok = False
        elif sym is not None or ident == "at":
            what = "`at`" if sym is None else f"{sym.kind} '{ident}'"
            state.diags.error(errors.DUPLICATE_NAME,
                              f"parameter '{ident}' would hide {what}; choose another name",
                              p.name.span)
            ok = False
        seen.add(ident)
        t = param_type(state, p.type)
        if t is None:
            ok = False
            continue
        if isinstance(t, model.EnumT):
            state.register_enum(t)
        specs.append(model.ParamSpec(ident, t, p.span))
    return tuple(specs) if ok else None


def lower_action(state: CheckState, decl: ast.ActionDecl, params: tuple[model.ParamSpec, ...],
                 agent: AgentInfo | None) -> model.Action:
    owner = f"agent '{agent.name}'" if agent is not None else "the robot"
    scope = Scope(f"action '{decl.name.ident}'", {p.name: p for p in params}, agent)
    lower = Lowerer(state)
    pre: model.Expr | None = None
    effects: list[model.Effect] = []
    assigned: dict[tuple[object, ...], ast.Assign] = {}
    for item in decl.body:
        if isinstance(item, ast.Pre):
            cond = lower.condition(item.condition, scope, "a `pre` condition")
            pre = cond if pre is None else model.BoolOp("and", pre, cond, item.span)
            continue
        for assign in item.assigns:
            effect = _effect(state, lower, assign, scope, owner)
            if effect is None:
                continue
            key = _target_key(effect.target)
            if key in assigned:
                state.diags.error(errors.BAD_ASSIGN,
                                  f"{_target_text(effect.target)} is assigned twice in action "
                                  f"'{decl.name.ident}' (first at line "
                                  f"{assigned[key].span.line}); effects happen at once",
                                  assign.target.span)
                continue
            assigned[key] = assign
            effects.append(effect)
    return model.Action(decl.name.ident, params, pre if pre is not None else model.TRUE,
                        tuple(effects), decl.span)


def _target_key(t: model.Target) -> tuple[object, ...]:
    match t:
        case model.AtTarget():
            return ("at",)
        case model.RobotVar():
            return ("robot", t.name)
        case model.AgentVar():
            return ("agent", t.agent, t.index, t.name)
        case model.SelfVar():
            return ("self", t.name)
        case _:
            assert_never(t)


def _target_text(t: model.Target) -> str:
    match t:
        case model.AtTarget():
            return "`at`"
        case model.AgentVar():
            return f"'{model.member_name(t.agent, t.index)}.{t.name}'"
        case model.RobotVar() | model.SelfVar():
            return f"'{t.name}'"
        case _:
            assert_never(t)


def _target(state: CheckState, lower: Lowerer, target: ast.Expr, scope: Scope, owner: str
            ) -> tuple[model.Target, model.Type] | None:
    agent = scope.self_agent
    d = state.diags
    not_own = (f"an agent's action can change only its own variables; "
               f"{owner} cannot change the robot's")
    if isinstance(target, ast.Name):
        ident = target.ident
        if ident == "at":
            if agent is not None:
                d.error(errors.BAD_ASSIGN, "an agent's action cannot move the robot (`at`)",
                        target.span)
                return None
            return model.AtTarget(target.span), model.PLACE
        if ident in scope.args:
            d.error(errors.BAD_ASSIGN,
                    f"'{ident}' is a parameter of {scope.where}; parameters cannot be assigned",
                    target.span)
            return None
        if agent is not None and ident in agent.var_decls:
            var = agent.vars.get(ident)
            return (model.SelfVar(ident, var.domain, target.span), var.domain) if var else None
        sym = state.symbols.get(ident)
        if sym is None:
            names = list(state.robot_vars) + (list(agent.var_decls) if agent else []) + ["at"]
            d.error(errors.UNKNOWN_NAME,
                    f"unknown variable '{ident}'{did_you_mean(ident, names)}", target.span)
            return None
        if sym.kind != "var":
            d.error(errors.BAD_ASSIGN,
                    f"'{ident}' is {a_kind(sym.kind)}, not a variable; only `at` and "
                    "variables can be assigned", target.span)
            return None
        if agent is not None:
            d.error(errors.BAD_ASSIGN, f"{not_own} ('{ident}')", target.span)
            return None
        var = state.robot_vars.get(ident)
        return (model.RobotVar(ident, var.domain, target.span), var.domain) if var else None
    if isinstance(target, ast.Attr):
        if isinstance(target.base, ast.Name) and state.symbol(target.base.ident, "robot"):
            if agent is not None:
                d.error(errors.BAD_ASSIGN, f"{not_own} ('{target.attr}')", target.span)
                return None
        elif target.attr in ("col", "row") and lower.member(
                target.base, scope, quiet=True) is not None:
            d.error(errors.BAD_ASSIGN,
                    "an agent's cell changes only through its `moves`", target.span)
            return None
        typed, t = lower.expr(target, scope)
        if t is None:
            return None
        if isinstance(typed, model.AgentVar) and agent is not None:
            d.error(errors.BAD_ASSIGN,
                    f"an agent's action can change only its own variables; "
                    f"{owner} cannot change another agent's", target.span)
            return None
        if isinstance(typed, (model.RobotVar, model.AgentVar, model.SelfVar)):
            return typed, t
    d.error(errors.BAD_ASSIGN, "only `at` and variables can be assigned", target.span)
    return None


def _effect(state: CheckState, lower: Lowerer, assign: ast.Assign, scope: Scope, owner: str
            ) -> model.Effect | None:
    resolved = _target(state, lower, assign.target, scope, owner)
    is_bool = resolved is not None and isinstance(resolved[1], model.BoolT)
    value, vt = (lower.cond if is_bool else lower.expr)(assign.value, scope)
    if resolved is None or vt is None:
        return None
    target, tt = resolved
    d = state.diags
    if assign.op != ":=":
        if not isinstance(tt, (model.IntT, model.StepT)):
            d.error(errors.TYPE_MISMATCH,
                    f"'{assign.op}' needs an integer variable, but {_target_text(target)} is "
                    f"{type_name(tt)}", assign.target.span)
            return None
        if not is_number(vt):
            d.error(errors.TYPE_MISMATCH,
                    f"'{assign.op}' needs a number, but this is {type_name(vt)}", assign.value.span)
            return None
        vt = model.INT if isinstance(vt, model.IntT) and isinstance(tt, model.IntT) else model.REAL
        value = model.Arith(assign.op[0], target, value, vt, assign.span)  # type: ignore[arg-type]
    if isinstance(tt, model.StepT):
        if not is_number(vt):
            d.error(errors.TYPE_MISMATCH,
                    f"{_target_text(target)} is {type_name(tt)}, but this is {type_name(vt)}",
                    assign.value.span)
            return None
        value = model.FloorStep(value, tt.lo, tt.step, tt.count, assign.value.span)
    elif isinstance(tt, model.IntT):
        if not is_number(vt):
            d.error(errors.TYPE_MISMATCH,
                    f"{_target_text(target)} is {type_name(tt)}, but this is {type_name(vt)}",
                    assign.value.span)
            return None
        if isinstance(vt, model.RealT):
            value = model.Floor(value, assign.value.span)
        if isinstance(value, model.Const) and tt.lo is not None and tt.hi is not None:
            number = value.value
            if isinstance(number, (int, float)) and not tt.lo <= math.floor(number) <= tt.hi:
                d.warning(errors.BAD_RANGE,
                          f"{_target_text(target)} := {math.floor(number)} is outside its range "
                          f"{tt.lo}..{tt.hi}, so {scope.where} is never enabled",
                          assign.value.span)
    elif not (type(tt) is type(vt) and (not isinstance(tt, model.EnumT) or tt == vt)):
        d.error(errors.TYPE_MISMATCH,
                f"{_target_text(target)} is {type_name(tt)}, but this is {type_name(vt)}",
                assign.value.span)
        return None
    return model.Effect(target, value, assign.span)


def declare_variables(state: CheckState) -> None:
    """Pass: robot and agent variables, and every action's signature."""
    robot = state.robot_decl
    if robot is not None:
        for item in robot.items:
            if isinstance(item, ast.VarDecl) and state.symbol(item.name.ident, "var"):
                var = check_var(state, item)
                if var is not None:
                    state.robot_vars[var.name] = var
        for name, decl in state.robot_action_decls.items():
            params = check_signature(state, decl)
            if params is not None:
                state.robot_action_params[name] = params
    for info in state.agents.values():
        for name, vdecl in info.var_decls.items():
            var = check_var(state, vdecl)
            if var is not None:
                info.vars[name] = var
        for name, adecl in info.action_decls.items():
            params = check_signature(state, adecl, info)
            if params is not None:
                info.action_params[name] = params


def lower_actions(state: CheckState) -> None:
    """Pass: every action's `pre` and effects."""
    for name, decl in state.robot_action_decls.items():
        params = state.robot_action_params.get(name)
        if params is not None:
            state.robot_actions.append(lower_action(state, decl, params, None))
    for info in state.agents.values():
        actions = []
        for name, adecl in info.action_decls.items():
            params = info.action_params.get(name)
            if params is not None:
                actions.append(lower_action(state, adecl, params, info))
        info.actions = tuple(actions)
