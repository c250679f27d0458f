"""A live session: a scenario run at real time while its inputs come from MeshCat.

`run_live` builds the scenario with `MeshcatControls` as the source of its
live inputs, and advances it in chunks of `CHUNK` of simulated time at real
time, reading the session's buttons between chunks: pause holds the clock
(the Simulator's real-time pacing restarts on resume), reset starts the run
over from its start state (the log with it), stop ends it. The Result holds
the live inputs as applied (``Result.live``): its CSV replays the session
(`drake_control.scenarios.live.InputSchedule.from_csv`).
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Callable

from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_control.errors import InputError
from drake_control.live.controls import PAUSE, RESET, STOP, MeshcatControls
from drake_control.scenarios.builder import Scenario, build_scenario
from drake_control.scenarios.config import ScenarioConfig
from drake_control.scenarios.results import Result, make_result
from drake_control.scenarios.simulation import HealthCheck, diverged

CHUNK = 0.05
"""[s] of simulated time between two looks at the buttons (and health checks)."""

PAUSE_POLL = 0.05
"""[s] of wall time between two looks at the buttons while paused."""


@contextlib.contextmanager
def _interrupt_as_stop(interrupted: list):
    """Ctrl-C (SIGINT) as the stop button while a session runs: it is noted
    in `interrupted` and the session ends between chunks, its state and its
    logs whole (an interrupt inside a step would leave them half-written).
    Only on the main thread, where Python's signal handlers run."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda *_: interrupted.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class LiveSession:
    """A scenario in MeshCat with its sliders and buttons, ready to run.

    Args:
        config: the scenario (resolved by `build_scenario`).
        meshcat: where it is shown and tuned.
    """

    def __init__(self, config: ScenarioConfig, meshcat: Meshcat):
        self.meshcat = meshcat
        self.controls = MeshcatControls(meshcat)
        self.scenario: Scenario = build_scenario(config, meshcat=meshcat, inputs=self.controls)
        self.simulator = Simulator(self.scenario.diagram)
        ApplySimulatorConfig(self.scenario.config.simulation.simulator, self.simulator)
        self.simulator.set_target_realtime_rate(1.0)
        self._clicks = {button: self.controls.clicks(button) for button in (PAUSE, RESET, STOP)}
        self.resets = 0
        self.paused_time = 0.0
        """[s] of wall time spent paused."""
        self._interrupted: list = []

    def _clicked(self, button: str) -> bool:
        """Whether `button` was clicked since the last look (each click once)."""
        clicks = self.controls.clicks(button)
        clicked = clicks > self._clicks[button]
        self._clicks[button] = clicks
        return clicked

    def _reset(self):
        """Back to the start state, with empty logs."""
        context = self.simulator.get_mutable_context()
        context.SetTimeStateAndParametersFrom(self.scenario.diagram.CreateDefaultContext())
        for logger in self.scenario.loggers.values():
            logger.FindMutableLog(context).Clear()
        self.simulator.Initialize()
        self.resets += 1

    def _paused(self) -> bool:
        """Waits while paused; False if stop was clicked meanwhile."""
        since = time.perf_counter()
        try:
            while not self._clicked(PAUSE):
                if self._clicked(STOP) or self._interrupted:
                    return False
                time.sleep(PAUSE_POLL)
        finally:
            self.paused_time += time.perf_counter() - since
        self.simulator.ResetStatistics()  # the pacing restarts from now
        return True

    def run(
        self,
        duration: float | None = None,
        progress: Callable[[float, float, float], None] | None = None,
    ) -> Result:
        """Runs for `duration` [s] of simulated time (the config's where None)
        at real time, or until stop is clicked (or Ctrl-C); returns the Result
        since the last reset.

        Raises:
            SimulationDiverged: as `simulate`.
        """
        duration = self.scenario.config.duration if duration is None else float(duration)
        if not duration > 0:
            raise InputError(f"a live session's duration must be > 0 s, got {duration}")
        simulator, scenario = self.simulator, self.scenario
        context = simulator.get_mutable_context()
        check = HealthCheck(scenario)
        simulator.Initialize()
        start, reported = time.perf_counter(), 0.0
        self._interrupted = interrupted = []
        try:
            with _interrupt_as_stop(interrupted):
                while context.get_time() < duration - 1e-9:
                    if interrupted or self._clicked(STOP):
                        break
                    if self._clicked(PAUSE) and not self._paused():
                        break
                    if self._clicked(RESET):
                        self._reset()
                        start, self.paused_time = time.perf_counter(), 0.0
                    chunks = math.floor(context.get_time() / CHUNK + 1e-9) + 1
                    simulator.AdvanceTo(min(round(chunks * CHUNK, 12), duration))
                    problem = check(context)
                    if problem:
                        raise RuntimeError(problem)
                    if progress is not None and context.get_time() >= reported + 1.0 - 1e-9:
                        reported = context.get_time()
                        rate = simulator.get_actual_realtime_rate()
                        progress(reported, duration, rate)
        except (InputError, RuntimeError) as error:
            failure = diverged(scenario, check, context, error)
            if failure is error:
                raise
            raise failure from error
        return make_result(scenario, context, time.perf_counter() - start - self.paused_time)
