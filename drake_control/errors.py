"""The library's own error types: what a user did wrong, and a run that went wrong.

The command line turns these (and only these) into one line and an exit
status; any other exception is a bug and keeps its traceback.
"""


class InputError(ValueError):
    """A bad input: a name, a value, a file. The message names it and the valid choices."""


class SimulationDiverged(RuntimeError):
    """The simulation left the physically meaningful range; says when and what."""
