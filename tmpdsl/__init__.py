"""tmpc: compile task-and-motion game specs (.tmp) into verified standalone controllers."""

__version__ = "0.1.0"
