"""The module paths of the flat layout of earlier versions (``drake_control.config``,
``drake_control.sweep``, ...), still importable: each names the module its
contents moved to, so that users' scripts and notebooks keep working.
"""

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

MOVED = {
    "config": "drake_control.scenarios",
    "scenario": "drake_control.scenarios.builder",
    "simulation": "drake_control.scenarios.simulation",
    "results": "drake_control.scenarios.results",
    "laws": "drake_control.scenarios.laws",
    "models": "drake_control.robots.models",
    "robot_file": "drake_control.robots.robot_file",
    "robot_setups": "drake_control.robots.setups",
    "joint_control": "drake_control.controllers.joint",
    "task_control": "drake_control.controllers.task",
    "force_control": "drake_control.controllers.force",
    "gains": "drake_control.controllers.gains",
    "null_space": "drake_control.controllers.null_space",
    "wrist_sensor": "drake_control.sensors.wrist",
    "ground_truth": "drake_control.sensors.ground_truth",
    "predictions": "drake_control.analysis.predictions",
    "sweep": "drake_control.analysis.sweep",
    "export": "drake_control.reports.export",
    "plotting": "drake_control.reports.plotting",
    "playback": "drake_control.reports.playback",
}
"""An old module's name and the module that holds its public names now."""


class MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``drake_control.<old name>`` as the module it moved to (one
    DeprecationWarning naming it)."""

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.rpartition(".")
        if package != "drake_control" or name not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        target = MOVED[spec.name.rpartition(".")[2]]
        warnings.warn(
            f"{spec.name} moved to {target}; import it from there (or from drake_control)",
            DeprecationWarning,
            stacklevel=3,
        )
        return importlib.import_module(target)

    def exec_module(self, module):
        """The module it moved to is already executed."""


def install():
    """Puts the finder on `sys.meta_path` (once)."""
    if not any(isinstance(finder, MovedModules) for finder in sys.meta_path):
        sys.meta_path.append(MovedModules())
