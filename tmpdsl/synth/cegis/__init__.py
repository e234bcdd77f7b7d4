"""The paper's synthesizer: candidate generation, Formula-1 verification, generalization
(Game -> CegisResult).

Wang et al., ICAPS 2016, "Policy Synthesis", as implemented here:

- **Ranking and round.** `round = {(s, s') : level(s) > level(s')}` with `level` the
  DistanceToGoal of `rank` over the robot part of a state. A non-goal state
  can only be kept by a move that lowers the level, so the policy is a multi-way `if` on the
  robot part (`Switch`) whose cases are the robot parts reachable from the start by
  level-decreasing moves; each case is a tree of the grammar
  `p(s) -> Γr(s)[i] | if test(s) then p(s) else p(s)` over tests on the agents.
- **inv** starts as Σ restricted to safe states whose robot part is one of those cases
  (other robot parts cannot occur while the level decreases); it loses the states (sets of
  states, when generalizing) from which every level-decreasing move is wrong.
- **Candidate generation** (per case; the sizes add up, so the smallest policy is the
  union of the smallest case trees): bottom-up enumeration by size with pruning by
  observational equivalence on the case's counterexample states (Udupa et al. 2013), a
  tree being consistent when at every counterexample it picks a move not known to be wrong
  there. Tests are the agent sets the counterexamples produced (`InCells` on a member's
  cells, `Eq` on its variables). A consistent candidate is also checked, without the
  solver, against the generalized sets; a few such rounds, then (or past an enumeration
  budget) a tree is induced from the sets (consistent, not necessarily smallest); the
  stats say how often.
- **Verification**: Formula 1 in Z3 (`encoding`, over `terms`), one persistent solver,
  `check(assumptions)` only: is there s in inv, not a goal, and an environment move such
  that p(s) is not enabled, or δ(s, ae, p(s)) leaves inv, or the level does not drop? Cases
  are verified in waves (every case whose successors are settled, one query per wave), so
  every successor's part of inv is final when a case is verified, and each case is settled
  once.
- **Generalization** of a counterexample (s, ae) for move m: the successor s' leaves inv
  because some agents stand in a failing relation to the robot's next pose (a requirement
  conjunct or an already removed set, read per member). Every state with the same robot part
  from which those agents can put themselves in the same relation in one round (the exact
  one-step preimage of that member set under the member's moves: relative pose, distance
  and orientation, to the robot's next place), whatever the other agents do, has m wrong as
  well. On a case's first counterexample this is done for every failure of every candidate
  move, and a state with no move left removes the case's whole losing set (a canonical
  union of products). The generalization is exact, so with or without it the verdicts
  agree; it needs the
  agents to move independently (assumptions and agent actions read one member each), else
  it falls back to the single state. `generalize=False` keeps single states throughout.
- A final check runs Formula 1 for the whole policy and the final inv in one query and
  checks that inv contains every initial state; only then is the answer "realizable".

The answer is never "unrealizable": "gave_up" means no policy relative to the ranking (an
initial state left inv), a size or time bound, or an unsupported construct (`reason`).

GR(1) games whose goals are all recurrence goals on the robot get a policy per goal mode
over one shared invariant (`gr1.synthesize_gr1`: the reach loop per mode on the game plus a
step flag, from every part the mode is entered in, to a fixpoint on the goal states the next
mode can be entered from; a MemoryPolicy). Other GR(1) games (fairness, reach goals beside
recurrence or several, goals reading an agent) are refused (`gr1.refusal`: the construct and
its place in the spec), never answered as a reach game.

The package, bottom up: `terms` (expressions as Z3 terms over a state copy), `rank` (the
ranking), `sets` (products of member sets), `base` (the search's shared state), `encoding`
(Formula 1), `generalization`, `enumeration`, `trees` (the Policy), `loop` (`synthesize`),
`gr1` (recurrence goals: a policy per goal mode; the refusal of other GR(1) games).
"""


from tmpdsl.synth.cegis import gr1
from tmpdsl.synth.cegis.base import GiveUp
from tmpdsl.synth.cegis.loop import Cegis, CegisResult, synthesize
from tmpdsl.synth.cegis.sets import Cube

# The names tests/synth/test_cegis.py imports (a cross-check test kept unchanged on purpose).
_Cegis = Cegis
_GiveUp = GiveUp

__all__ = ["Cegis", "CegisResult", "Cube", "GiveUp", "gr1", "synthesize"]
