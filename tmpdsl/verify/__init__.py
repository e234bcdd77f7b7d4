"""Closed-loop verification of an emitted controller against its game: state by state
(`tmpdsl.verify.states`) or set-based over the agents' cells (`tmpdsl.verify.sets`)."""
