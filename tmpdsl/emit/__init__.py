"""Emission: a policy and its game -> the standalone controller module's text
(`tmpdsl.emit.controller.emit`; codegen/*.j2 only formats the view model built here)."""

from tmpdsl.emit.controller import emit

__all__ = ["emit"]
