"""Why a spec is unrealizable (`tmpc explain`): cheap causes, a minimal unrealizable core,
the trap in the spec's terms and checked repairs (docs/explain.md).

- `causes`: what the robot alone cannot do (graph components, energy, the outline) and the
  vacuity checks read as causes, before any game is solved;
- `variants`: specs with statements left out or numbers changed, and the engine's cached
  verdict on each (the oracle);
- `core`: the minimal unrealizable core by delta debugging;
- `trap`: one losing play as a numbered story, and what each agent holds and blocks;
- `repair`: the nearest realizable values of the core's numbers, by bisection;
- `run`: the pipeline (Source -> Explanation); `report`: text and JSON;
- `cli`: `tmpc explain` and the compile's short form; `lsp`: the language server's worker.
"""
