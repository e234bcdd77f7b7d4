"""`tmpc export`: the exported GR(1) games mean exactly the reference semantics.

The omega export is solved by omega itself (skipped when `omega`/`dd` are not installed);
its winning set is compared state by state with `semantics.solve_explicit`. The slugs
export is parsed back by a small reader of the structured-slugs subset we emit, translated
to omega's syntax and solved under slugs' Mealy GR(1) semantics, so the slugs text is
checked for meaning, not just for form (slugs itself is not on PyPI or in Debian here).
"""

from __future__ import annotations

import dataclasses
import itertools
import random
import re
import subprocess
import sys

import numpy as np
import pytest

from tests.support.game_fixtures import corridor_spec, line_graph
from tests.support.random_games import random_game, random_games
from tmpdsl import model as m
from tmpdsl.export import (
    FALSE,
    TRUE,
    And,
    Const,
    Eq,
    ExportError,
    Le,
    Not,
    Or,
    Range,
    Shift,
    VarRef,
    _diagram,
    export_omega,
    export_slugs,
    to_gr1_mealy,
    to_gr1_moore,
)
from tmpdsl.game import semantics as sem
from tmpdsl.game.lower import lower


def _realizable(game) -> bool:
    rank = sem.solve_explicit(game)
    return all(s in rank for s in sem.initial_states(game))


def _load(text: str) -> dict:
    ns: dict = {"__name__": "exported"}
    exec(compile(text, "<exported>", "exec"), ns)  # noqa: S102 - the module under test
    return ns


def _corridor(**kw):
    return lower(corridor_spec(**kw), line_graph(kw.get("places") or [
        ("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]))


# ---------------------------------------------------------------- the formula IR itself


def _eval(f, env: dict) -> bool:
    match f:
        case Eq(var=v, value=k):
            return env[v] == k
        case Range(var=v, lo=lo, hi=hi):
            return lo <= env[v] <= hi
        case Shift(target=t, source=s, k=k):
            return env[t] == env[s] + k
        case Le(left=a, right=b, k=k):
            return env[a] <= env[b] + k
        case And(items=items):
            return all(_eval(i, env) for i in items)
        case Or(items=items):
            return any(_eval(i, env) for i in items)
        case Not(item=i):
            return not _eval(i, env)
        case Const(value=v):
            return v
    raise AssertionError(f)


@pytest.mark.parametrize("seed", range(20))
def test_diagram_is_exact(seed):
    rng = random.Random(seed)
    dims = [rng.randint(1, 5) for _ in range(rng.randint(1, 3))]
    refs = [VarRef(f"v{i}") for i in range(len(dims))]
    arr = np.array([rng.random() < 0.4 for _ in range(int(np.prod(dims)))], dtype=np.int64)
    arr = arr.reshape(dims)
    f = _diagram(arr, refs, dims, lambda v: TRUE if v else FALSE, None)
    for idx in itertools.product(*(range(d) for d in dims)):
        assert _eval(f, dict(zip(refs, idx))) == bool(arr[idx])


@pytest.mark.parametrize("seed", range(20))
def test_value_diagram_is_exact(seed):
    """Tables of values (effects), with the shift form `t = s + k` and -1 = out of range."""
    rng = random.Random(seed)
    n, size = rng.randint(3, 8), rng.randint(3, 9)
    k = rng.randint(-3, 3)
    other = rng.randint(1, 3)
    rows = []
    for j in range(other):
        if rng.random() < 0.5:
            rows.append([i + k if 0 <= i + k < size else -1 for i in range(n)])
        else:
            rows.append([rng.randint(-1, size - 1) for _ in range(n)])
    arr = np.array(rows, dtype=np.int64)
    refs = [VarRef("o"), VarRef("s")]
    target = VarRef("t", True)
    f = _diagram(arr, refs, [other, n], lambda v: FALSE if v < 0 else Eq(target, int(v)),
                 (target, size))
    for j in range(other):
        for i in range(n):
            for t in range(-2, size + 6):
                want = arr[j, i] == t and t >= 0
                assert _eval(f, {refs[0]: j, refs[1]: i, target: t}) == want, (j, i, t)


# ---------------------------------------------------------------- omega (Moore) export


def _omega_winning(game):
    pytest.importorskip("omega")
    pytest.importorskip("dd.cudd")
    ns = _load(export_omega(game))
    aut, z = ns["winning_set"]()
    return ns, aut, z


def _check_states(game, ns, aut, z, states):
    g = to_gr1_moore(game)
    names = [v.name for v in g.vars]
    comp_names = names[:len(game.components)]
    order = [i for i, c in enumerate(game.components) if c.owner == "agent"] + \
            [i for i, c in enumerate(game.components) if c.owner != "agent"]
    shadows = {v.name: v.size - 1 for v in g.vars if v.name.startswith("sh_")}
    rank = sem.solve_explicit(game)
    for s in states:
        values = {comp_names[k]: s[c] for k, c in enumerate(order)}
        values.update(shadows)  # no pending robot write
        values["won"] = 0
        won = aut.let(values, z) == aut.true
        assert won == (s in rank), (s, game.state_mapping(s))


@pytest.mark.parametrize("seed", range(60))
def test_omega_winning_set_equals_reference(seed):
    """Every state of a random small game: in omega's winning set iff the reference wins."""
    game = random_game(seed)
    ns, aut, z = _omega_winning(game)
    _check_states(game, ns, aut, z, list(sem.all_states(game)))
    ok, _, _ = ns["solve"]()
    assert ok == _realizable(game)


@pytest.mark.parametrize("kw", [
    {}, {"clearance": 3.0}, {"step": 2}, {"cols": 2, "rows": 2},
    {"energy": 6}, {"energy": 3},
    {"outline": m.OSeq((m.ORepeat(m.OAction("move", None), "*"), m.OAction("pick", None)))},
    {"outline": m.OSeq((m.OAction("wait", None), m.OAction("pick", None)))},
])
def test_omega_corridor(kw):
    game = _corridor(**kw)
    ns, aut, z = _omega_winning(game)
    _check_states(game, ns, aut, z, list(sem.all_states(game)))
    assert ns["solve"]()[0] == _realizable(game)


def _col(op, k):
    return m.Compare(op, m.AgentCell("chef", None, "col"), m.Const(k, m.INT))


_AWAY = m.Compare(">=", m.Distance(m.RobotPos(), m.AgentPos("chef", None)), m.Const(1.5, m.REAL))
_INVARIANTS = [_col("!=", 1), _col("==", 0), _col("<=", 1), _AWAY,
               m.BoolOp("or", _col("==", 2), _AWAY)]


@pytest.mark.parametrize("step", [1, 2])
@pytest.mark.parametrize("inv", range(len(_INVARIANTS)))
def test_assume_always_filters_env_moves_and_deadlock_wins(inv, step):
    """`assume always` restricts the agents' moves (checked on the next state, robot's next
    place included); where no env move is left the robot wins, as in the reference."""
    spec = corridor_spec(clearance=1.5, step=step)
    spec = dataclasses.replace(spec, assumes=(m.Assume("a", "always", _INVARIANTS[inv]),))
    game = lower(spec, line_graph([("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]))
    ns, aut, z = _omega_winning(game)
    _check_states(game, ns, aut, z, list(sem.all_states(game)))
    assert ns["solve"]()[0] == _realizable(game)
    assert _slugs_realizable(game) == _realizable(game)
    for s in sem.all_states(game):
        g2 = _restart(game, s)
        assert _slugs_realizable(g2) == _realizable(g2), game.state_mapping(s)


def test_omega_verdicts_include_both_answers():
    """The random games used above are not all realizable nor all unrealizable."""
    verdicts = {_realizable(g) for _, g in random_games(30)}
    assert verdicts == {True, False}


def test_omega_module_runs_standalone(tmp_path):
    pytest.importorskip("omega")
    for kw, code in (({}, 0), ({"clearance": 3.0}, 3)):
        game = _corridor(**kw)
        assert _realizable(game) == (code == 0)
        path = tmp_path / "g.py"
        path.write_text(export_omega(game, "g.py"))
        r = subprocess.run([sys.executable, str(path)], capture_output=True, check=False, text=True,
                           timeout=120)
        assert r.returncode == code, r.stderr
        assert r.stdout.strip() == ("realizable" if code == 0 else "unrealizable")


def test_robot_written_agent_variable_travels_in_a_shadow():
    """A robot action that writes an agent variable: the env's next value is the robot's
    write unless the agent's own action writes it."""
    spec = corridor_spec()
    door = m.Agent("door", None, None, None, None, (m.Var("open", m.BOOL, False),),
                   (m.Action("shut", (), m.TRUE,
                             (m.Effect(m.SelfVar("open", m.BOOL), m.Const(False, m.BOOL)),)),
                    m.Action("idle", (), m.TRUE, ())))
    robot = spec.robot
    openit = m.Action("open", (), m.Compare("==", m.At(), m.PlaceLit("mid")),
                      (m.Effect(m.AgentVar("door", None, "open", m.BOOL), m.Const(True, m.BOOL)),))
    pick = robot.actions[1]
    pick = dataclasses.replace(pick, pre=m.BoolOp("and", pick.pre,
                                                  m.AgentVar("door", None, "open", m.BOOL)))
    robot = dataclasses.replace(robot, actions=(robot.actions[0], pick, robot.actions[2], openit))
    spec = dataclasses.replace(spec, robot=robot, agents=spec.agents + (door,))
    game = lower(spec, line_graph([("dock", 0.5, 0.5), ("mid", 2.5, 0.5), ("sink", 4.5, 0.5)]))
    assert any(v.name.startswith("sh_") for v in to_gr1_moore(game).vars)
    ns, aut, z = _omega_winning(game)
    _check_states(game, ns, aut, z, list(sem.all_states(game)))
    assert ns["solve"]()[0] == _realizable(game)
    assert _slugs_realizable(game) == _realizable(game)


# ---------------------------------------------------------------- slugs (Mealy) export


_SECTION = re.compile(r"^\[([A-Z_]+)\]$")
_DECL = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*):(\d+)\.\.\.(\d+)$")
_TOKEN = re.compile(r"\s*(?:(\d+)|([A-Za-z_][A-Za-z0-9_]*'?)|(<=|>=|!=|->|<->|[()&|!=<>+]))")


def parse_slugs(text: str) -> dict:
    """Sections of a structured-slugs file: declarations and formula lines (checked to be
    well formed: balanced, only declared variables, primes only on declared names)."""
    sections: dict[str, list[str]] = {}
    current = None
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        head = _SECTION.match(line)
        if head:
            current = head.group(1)
            assert current not in sections, f"section {current} twice"
            sections[current] = []
            continue
        assert current is not None, line
        sections[current].append(line)
    assert set(sections) <= {"INPUT", "OUTPUT", "ENV_INIT", "SYS_INIT", "ENV_TRANS",
                             "SYS_TRANS", "ENV_LIVENESS", "SYS_LIVENESS"}
    decls = {}
    for kind in ("INPUT", "OUTPUT"):
        for line in sections.get(kind, []):
            d = _DECL.match(line)
            assert d, f"bad declaration {line!r}"
            assert d.group(1) not in decls
            decls[d.group(1)] = (kind, int(d.group(2)), int(d.group(3)))
    for kind in ("ENV_INIT", "SYS_INIT", "ENV_TRANS", "SYS_TRANS", "ENV_LIVENESS", "SYS_LIVENESS"):
        for line in sections.get(kind, []):
            depth = 0
            pos = 0
            while pos < len(line):
                t = _TOKEN.match(line, pos)
                assert t and t.end() > pos, f"bad token at {line[pos:pos + 20]!r}"
                pos = t.end()
                if t.group(2) and t.group(2) not in ("TRUE", "FALSE"):
                    name = t.group(2).rstrip("'")
                    assert name in decls, f"undeclared {name}"
                    if t.group(2).endswith("'"):
                        assert kind.endswith("TRANS"), f"primed {name} in {kind}"
                        if kind == "ENV_TRANS":
                            assert decls[name][0] == "INPUT", f"ENV_TRANS reads {name}'"
                depth += {"(": 1, ")": -1}.get(t.group(3) or "", 0)
                assert depth >= 0
            assert depth == 0, line
    return {"decls": decls, **sections}


def _to_omega(line: str) -> str:
    out = []
    for t in _TOKEN.finditer(line):
        num, name, op = t.groups()
        if num:
            out.append(num)
        elif name:
            out.append(name)
        else:
            out.append({"&": r"/\ ", "|": r"\/ ", "!": "~", "->": "=>", "<->": "<=>",
                        "!=": "#"}.get(op, op))
    return " ".join(out)


def _slugs_realizable(game) -> bool:
    """Solve the slugs text with omega under slugs' semantics: Mealy (`moore=False`), the
    environment first (`plus_one=False`), `\\A x: EnvInit => \\E y: SysInit /\\ Win`."""
    pytest.importorskip("omega")
    import contextlib
    import io

    from omega.games import gr1
    from omega.symbolic import temporal as trl

    parsed = parse_slugs(export_slugs(game))
    aut = trl.Automaton()
    aut.declare_variables(**{k: (lo, hi) for k, (_, lo, hi) in parsed["decls"].items()})
    aut.varlist.update(env=[k for k, v in parsed["decls"].items() if v[0] == "INPUT"],
                       sys=[k for k, v in parsed["decls"].items() if v[0] == "OUTPUT"])

    def conj(kind):
        u = aut.true
        for line in parsed.get(kind, []):
            u &= aut.add_expr(_to_omega(line))
        return u

    aut.init["env"] = conj("ENV_INIT")
    aut.init["sys"] = conj("SYS_INIT")
    aut.action["env"] = conj("ENV_TRANS")
    aut.action["sys"] = conj("SYS_TRANS")
    aut.win["[]<>"] = [conj("SYS_LIVENESS")]
    aut.win["<>[]"] = [aut.false]
    aut.moore = False
    aut.plus_one = False
    aut.qinit = r"\A \E"
    z, _, _ = gr1.solve_streett_game(aut)
    with contextlib.redirect_stdout(io.StringIO()):
        return bool(gr1.is_realizable(z, aut))


def _restart(game, state):
    """The same game started in `state` (robot components fixed, agents' too)."""
    robot = [(c, state[c]) for c, comp in enumerate(game.components) if comp.owner != "agent"]
    agents = [(c, (state[c],)) for c, comp in enumerate(game.components) if comp.owner == "agent"]
    return dataclasses.replace(game, init_robot=tuple(robot), init_members=tuple(agents),
                               initially=m.TRUE)


@pytest.mark.parametrize("seed", range(40))
def test_slugs_realizability_equals_reference(seed):
    game = random_game(seed, max_states=600)
    assert _slugs_realizable(game) == _realizable(game)
    rng = random.Random(seed)
    states = list(sem.all_states(game))
    for s in rng.sample(states, min(4, len(states))):
        g2 = _restart(game, s)
        assert _slugs_realizable(g2) == _realizable(g2), game.state_mapping(s)


@pytest.mark.parametrize("kw", [{}, {"clearance": 3.0}, {"energy": 6}, {"energy": 3},
                                {"cols": 2, "rows": 2, "step": 2}])
def test_slugs_corridor(kw):
    game = _corridor(**kw)
    assert _slugs_realizable(game) == _realizable(game)


def test_slugs_text_is_well_formed_structured_slugs():
    text = export_slugs(_corridor(energy=5))
    parsed = parse_slugs(text)
    assert {"INPUT", "OUTPUT", "ENV_INIT", "SYS_INIT", "ENV_TRANS", "SYS_TRANS",
            "SYS_LIVENESS"} <= set(parsed)
    assert parsed["decls"]["at"][0] == "OUTPUT"
    assert parsed["decls"]["chef_col"][0] == "INPUT"
    assert parsed["SYS_LIVENESS"] == ["won = 1"]
    # Slugs identifiers: no brackets or dots from the game's component names.
    assert all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", k) for k in parsed["decls"])


def test_mealy_and_moore_games_have_the_same_variables_of_the_game():
    game = random_game(3)
    moore = {v.name for v in to_gr1_moore(game).vars}
    mealy = {v.name for v in to_gr1_mealy(game).vars}
    assert moore <= mealy
    assert all(n.startswith("nx_") for n in mealy - moore)


def test_agent_step_is_arithmetic_on_bits_not_a_table():
    """|c' - c| <= step is written with `+` and `<=` (both compilers bit-blast it), not as
    one case per cell; its meaning is checked by the winning-set tests above (steps 1, 2)."""
    game = _corridor(cols=4, rows=4, step=2)
    text = export_slugs(game)
    assert "chef_col' <= chef_col + 2" in text and "chef_col <= chef_col' + 2" in text
    assert "chef_row' <= chef_row + 2" in text
    assert "chef_col' <= chef_col + 2" in export_omega(game)
    env = to_gr1_moore(game).env_trans
    assert Le(VarRef("chef_col", True), VarRef("chef_col"), 2) in env.items


@pytest.mark.slow
def test_open_room_exports_at_n64(tmp_path):
    """The open room at N = 64 (a 4-million-entry table under the old per-state
    tabulation, which refused it) exports to both formats."""
    from pathlib import Path

    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.source import Source

    spec = Path(__file__).resolve().parents[2] / "specs" / "room.tmp"
    game = compile_spec(Source.from_file(str(spec)), CompileOptions(
        overrides=(("N", "64"),), until="lower", cache_dir=str(tmp_path / "cache"))).game
    text = export_slugs(game)
    parsed = parse_slugs(text)
    assert parsed["decls"]["chef_0_col"] == ("INPUT", 0, 63)
    assert "def solve" in export_omega(game)


def test_huge_table_is_an_export_error(monkeypatch):
    import tmpdsl.export as ex
    monkeypatch.setattr(ex, "MAX_TABLE", 2)
    with pytest.raises(ExportError, match="table"):
        export_omega(_corridor())


# ---------------------------------------------------------------- the command line


def test_cli_export_kitchen_agrees_with_the_exact_engine(tmp_path):
    """`tmpc export` on a parsed spec: omega's verdict equals tmpc's exact engine's."""
    pytest.importorskip("omega")
    from pathlib import Path

    from tmpdsl.cli import main
    from tmpdsl.driver import CompileOptions, compile_spec
    from tmpdsl.source import Source
    from tmpdsl.synth import exact

    spec = Path(__file__).resolve().parents[2] / "specs" / "kitchen.tmp"
    out = tmp_path / "kitchen_omega.py"
    assert main(["export", str(spec), "-D", "N=3", "--to", "omega", "-o", str(out),
                 "--cache-dir", str(tmp_path / "cache")]) == 0
    r = subprocess.run([sys.executable, str(out)], capture_output=True, check=False, text=True, timeout=300)
    game = compile_spec(Source.from_file(str(spec)), CompileOptions(
        overrides=(("N", "3"),), until="lower", cache_dir=str(tmp_path / "cache"))).game
    want = exact.solve(game).realizable
    assert r.returncode == (0 if want else 3), r.stderr
    slugs = tmp_path / "kitchen.slugs"
    assert main(["export", str(spec), "-D", "N=3", "--to", "slugs", "-o", str(slugs),
                 "--cache-dir", str(tmp_path / "cache")]) == 0
    parsed = parse_slugs(slugs.read_text())
    assert {"chef_0_col", "chef_1_row"} <= {k for k, v in parsed["decls"].items()
                                            if v[0] == "INPUT"}


def test_cli_export_reports_a_bad_spec(tmp_path, capsys):
    from tmpdsl.cli import main

    bad = tmp_path / "bad.tmp"
    bad.write_text("robot r {\n")
    assert main(["export", str(bad), "--to", "slugs", "-o", str(tmp_path / "x.slugs")]) == 1
    assert not (tmp_path / "x.slugs").exists()


def bench_module():
    """benchmarks/kitchen.py as a module (its tulip encoding and finder)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "kitchen.py"
    spec = importlib.util.spec_from_file_location("bench_kitchen", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = bench  # its dataclasses look their module up while defined
    spec.loader.exec_module(bench)
    return bench


def tulip_realizable(game, path) -> bool:
    """tulip's verdict on `game` exported to `path` (run in tulip's own environment; the
    calling test is skipped when tulip is not installed)."""
    import json
    from pathlib import Path

    bench = bench_module()
    tp = bench.tulip_python()
    if tp is None:
        pytest.skip("tulip is not installed")
    path.write_text(json.dumps(bench.tulip_spec(game)))
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "kitchen.py"
    r = subprocess.run([tp, str(script), "--child", "tulip", str(path)],
                       capture_output=True, check=False, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return bool(json.loads(r.stdout.strip().splitlines()[-1])["verdict"] == "realizable")


@pytest.mark.slow
def test_tulip_verdicts_equal_reference(tmp_path):
    """tulip (in its own environment, see docs/benchmark.md) on the exported game: skipped
    when it is not installed."""
    games = [random_game(s, max_states=400) for s in (0, 1, 27, 30)]
    games.append(_corridor(clearance=1.5, step=1))
    verdicts = set()
    for k, game in enumerate(games):
        got = tulip_realizable(game, tmp_path / f"g{k}.json")
        assert got == _realizable(game), k
        verdicts.add(got)
    assert verdicts == {True, False}
