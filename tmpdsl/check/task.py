"""Pass: the task — outlines (actions exist, arguments fit, one type per `?x`), goals,
requirements and assumptions (boolean; an `always` assumption may not read robot state).
"""

from __future__ import annotations

from tmpdsl import errors, model
from tmpdsl.check.constants import const
from tmpdsl.check.exprs import Lowerer, Scope, robot_state_in, type_name
from tmpdsl.check.state import CheckState, did_you_mean
from tmpdsl.exhaustive import assert_never
from tmpdsl.syntax import ast

ArgValue = model.Const | model.PlaceLit | model.UnknownArg | None
WILDCARD = "_"  # an outline argument written `_` matches any value


class OutlineChecker:
    def __init__(self, state: CheckState, decl: ast.OutlineDecl) -> None:
        self.state = state
        self.decl = decl
        self.unknowns: dict[str, model.ParamSpec] = {}
        self.lower = Lowerer(state)

    def regex(self, r: ast.Regex) -> model.Regex:
        match r:
            case ast.OAction():
                return self.action(r)
            case ast.OSeq():
                return model.OSeq(tuple(self.regex(i) for i in r.items), r.span)
            case ast.OAlt():
                return model.OAlt(tuple(self.regex(i) for i in r.items), r.span)
            case ast.ORepeat():
                return model.ORepeat(self.regex(r.body), r.op, r.span)
            case _:
                assert_never(r)

    def action(self, r: ast.OAction) -> model.OAction:
        state = self.state
        name = r.name.ident
        if name not in state.robot_action_decls:
            sym = state.symbols.get(name)
            if sym is not None and sym.kind != "action":
                msg = f"'{name}' is a {sym.kind}, not a robot action"
            else:
                agent_owner = [a for a, i in state.agents.items() if name in i.action_decls]
                hint = did_you_mean(name, state.robot_action_decls)
                msg = f"unknown robot action '{name}'{hint}"
                if agent_owner and not hint:
                    msg += f" (agent '{agent_owner[0]}' has one; an outline lists robot actions)"
            state.diags.error(errors.OUTLINE_ERROR, msg, r.name.span)
            return model.OAction(name, None, r.span)
        if r.args is None:
            return model.OAction(name, None, r.span)
        params = state.robot_action_params.get(name)
        decl = state.robot_action_decls[name]
        if params is None:
            return model.OAction(name, None, r.span)
        if len(r.args) != len(decl.params):
            state.diags.error(errors.BAD_ARGUMENT,
                              f"action '{name}' takes {len(decl.params)} argument"
                              f"{'' if len(decl.params) == 1 else 's'}, not {len(r.args)}",
                              r.span)
            return model.OAction(name, None, r.span)
        args = tuple(self.argument(a, p, name) for a, p in zip(r.args, params))
        return model.OAction(name, args, r.span)

    def argument(self, arg: ast.OutlineArg, param: model.ParamSpec, action: str) -> ArgValue:
        state = self.state
        if isinstance(arg, ast.Unknown):
            prior = self.unknowns.get(arg.name)
            if prior is None:
                self.unknowns[arg.name] = model.ParamSpec(arg.name, param.type, arg.span)
            elif prior.type != param.type:
                state.diags.error(
                    errors.OUTLINE_ERROR,
                    f"?{arg.name} is used as {type_name(param.type)} here ('{param.name}' of "
                    f"'{action}') but as {type_name(prior.type)} at line {prior.span.line}; "
                    "one unknown takes one value", arg.span)
            return model.UnknownArg(arg.name, arg.span)
        if isinstance(arg, ast.Name) and arg.ident == WILDCARD:
            return None
        value, t = self.lower.expr(arg, Scope(f"outline '{self.decl.name.ident}'"))
        if t is None:
            return None
        expected = param.type
        if isinstance(expected, model.PlaceT):
            if isinstance(value, model.PlaceLit):
                return value
        elif isinstance(expected, model.EnumT):
            if isinstance(value, model.Const) and t == expected:
                return value
        elif isinstance(value, model.Const) and isinstance(t, (model.IntT, model.RealT)):
            n = const(state).as_integer(value.value, arg.span, "an outline argument")  # type: ignore[arg-type]
            if n is None:
                return None
            assert expected.lo is not None and expected.hi is not None
            if expected.lo <= n <= expected.hi:
                return model.Const(n, expected, value.span)
            state.diags.error(errors.OUTLINE_ERROR,
                              f"{n} is outside the range {expected.lo}..{expected.hi} of "
                              f"'{param.name}'", arg.span)
            return None
        state.diags.error(errors.OUTLINE_ERROR,
                          f"'{param.name}' of action '{action}' takes a constant "
                          f"{type_name(expected)}, but this is {type_name(t)}"
                          + ("" if isinstance(value, (model.Const, model.PlaceLit))
                             else " (use ?x for a value the policy chooses)"), arg.span)
        return None


def check_task(state: CheckState) -> None:
    lower = Lowerer(state)
    for decl in state.tree.decls:
        match decl:
            case ast.OutlineDecl():
                oc = OutlineChecker(state, decl)
                regex = oc.regex(decl.regex)
                state.outlines.append(model.Outline(decl.name.ident, regex,
                                                    tuple(oc.unknowns.items()), decl.span))
            case ast.GoalDecl():
                body = lower.condition(decl.body, Scope(f"goal '{decl.name.ident}'"),
                                       "a goal")
                state.goals.append(model.Goal(decl.name.ident, decl.kind, body, decl.span))
            case ast.RequireDecl():
                body = lower.condition(decl.body, Scope(f"requirement '{decl.name.ident}'"),
                                       "a requirement")
                state.requires.append(model.Require(decl.name.ident, body, decl.span))
            case ast.AssumeDecl():
                body = lower.condition(decl.body, Scope(f"assumption '{decl.name.ident}'"),
                                       "an assumption")
                if decl.kind == "always":
                    culprit = robot_state_in(body)
                    if culprit is not None:
                        state.diags.error(
                            errors.ROBOT_STATE_IN_ASSUME,
                            "an `always` assumption restricts the environment and may not "
                            "mention the robot's state (its place, position or variables)",
                            culprit.span)
                state.assumes.append(model.Assume(decl.name.ident, decl.kind, body, decl.span))
            case (ast.ParamDecl() | ast.TypeDecl() | ast.Workspace() | ast.RobotDecl()
                  | ast.AgentDecl()):
                pass
            case _:
                raise AssertionError(f"unhandled declaration {type(decl).__name__}")
