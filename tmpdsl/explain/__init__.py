"""Why a spec is unrealizable (`tmpc explain`): cheap causes, a minimal unrealizable core,
the trap in the spec's terms and checked repairs.

- `causes`: what the robot alone cannot do (graph components, energy, the outline) and the
  vacuity checks read as causes, before any game is solved;
- `variants`: specs with statements left out or numbers changed, and the engine's cached
  verdict on each;
- `core`: the minimal unrealizable core by delta debugging;
"""
