"""The ``drake-control`` command line: its arguments (`arguments`) and its commands (`commands`)."""

from drake_control.cli.commands import main

__all__ = ["main"]
