"""Live inputs scripted as a schedule (`InputSchedule`, the same path as
MeshCat's sliders): the force follows a new reference by the approach's
minimum-jerk rise, a gain change and a tare are bumpless (bounds derived
from the smoothing filter), the deadband stops a biased sensor's drift, and
a logged session replays bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drake_control import build_scenario, load_scenario, simulate
from drake_control.errors import InputError
from drake_control.references.trajectories import minimum_jerk
from drake_control.reports.export import write_csv
from drake_control.scenarios.live import (
    SETTLING,
    InputSchedule,
    live_keys,
    smoothing_filter,
)
from drake_control.scenarios.registry import resolve

STEP = 1e-3
"""[s] The scenarios' time step."""


def _live_run(name, changes, **overrides):
    config = load_scenario(name, **overrides)
    return simulate(build_scenario(config, inputs=InputSchedule.from_changes(changes)))


@pytest.fixture(scope="module")
def new_reference():
    """force-direct on arm6: 10 N, then 20 N from t = 1.5 s."""
    return _live_run("force-direct", [(1.5, "force_reference", 20.0)], duration=3.0)


def test_each_scenario_has_the_live_inputs_of_its_quantities():
    joint = live_keys(resolve(load_scenario("joint-pd-gravity")))
    assert list(joint) == ["gains.natural_frequency", "wall.offset", "wall.mount_stiffness"]
    force = live_keys(resolve(load_scenario("force-parallel")))
    assert {"force_reference", "force.admittance_damping", "force.approach_speed"} <= set(force)
    assert {"motion.slide_speed", "tare"} <= set(force)
    assert "motion.slide_speed" not in live_keys(resolve(load_scenario("force-direct")))
    fixed = live_keys(resolve(load_scenario("joint-pd", kp=[100.0] * 6, kd=20.0)))
    assert "kd" in fixed and "kp" not in fixed  # kp as a list has no one slider


def test_an_unknown_input_or_a_value_outside_its_range_is_refused_in_one_line():
    config = load_scenario("force-direct", duration=0.1)
    with pytest.raises(InputError, match=r"unknown live input 'force_ref'.*force_reference"):
        build_scenario(config, inputs=InputSchedule.from_changes([(0.0, "force_ref", 5.0)]))
    with pytest.raises(InputError, match=r"force_reference = 90 N is outside its range 0 to 60 N"):
        build_scenario(config, inputs=InputSchedule.from_changes([(0.0, "force_reference", 90)]))
    with pytest.raises(InputError, match="times are >= 0 s"):
        InputSchedule.from_changes([(-1.0, "force_reference", 5.0)])


def test_the_force_follows_a_new_reference_by_the_minimum_jerk_rise(new_reference):
    """The reference rises from 10 N to 20 N over force.ramp_time as at
    contact (to 1e-9 N), from the poll that applied it; 0.5 s after the rise
    the wall's force is 20 N within 0.05 N."""
    result = new_reference
    config = resolve(load_scenario("force-direct"))
    applied = result.live["live_force_reference [N]"]
    changed = int(np.argmax(applied == 20.0))  # the first step that ran with it
    t_change = result.t[changed] - STEP  # the poll at the start of that step
    assert t_change == pytest.approx(1.5, abs=1e-9)
    ramp = config.force.ramp_time
    desired = result.along_normal(result.force_desired)
    rising = (result.t > t_change) & (result.t < t_change + ramp + 0.1)
    # Logged at t: the reference the approach computed at the step's start.
    tau = (result.t[rising] - STEP - t_change) / ramp
    expected = [10.0 + 10.0 * minimum_jerk(x)[0] for x in tau]
    np.testing.assert_allclose(desired[rising], expected, rtol=0, atol=1e-9)
    late = result.t > t_change + ramp + 0.5
    assert np.abs(result.force_normal[late] - 20.0).max() < 0.05


def _effect_steps(run, plain, since: float) -> np.ndarray:
    """|d(u_run - u_plain)| per step after `since` (T', n): what a change did
    to the torques' steps."""
    effect = np.diff(run.actuation - plain.actuation, axis=0)
    return np.abs(effect[run.t[1:] > since])


def _assert_ramped(smooth, instant, plain, since: float, margin: float = 1.05):
    """A live change spread by the smoothing filter (`smooth`): by
    superposition its effect on the torques (against `plain`, the run
    without it) is the effect of the same change made within a step
    (`instant`), filtered; a step of it then moves by at most the filter's
    peak share of a step, w T / e (w = SETTLING / ramp_time), of that
    effect's whole variation, times `margin` for the loop's nonlinearity."""
    smooth = _effect_steps(smooth, plain, since)
    instant = _effect_steps(instant, plain, since)
    share = SETTLING / 0.5 / math.e * STEP
    variation = instant.sum(axis=0)
    assert instant.max() > 20 * smooth.max(), "the instant change must be a visible jump"
    assert np.all(smooth.max(axis=0) <= margin * share * variation), (smooth.max(0), variation)


def test_a_gain_change_makes_no_step_beyond_what_the_new_gains_ask_of_the_error():
    """joint-pd on arm6 holding its start, where gravity bends it (7.4 has no
    gravity term: a steady error), its natural frequency raised by half at
    1.2 s: ramped over live.ramp_time (`_assert_ramped`)."""
    omega = resolve(load_scenario("joint-pd")).gains.natural_frequency
    change = [(1.2, "gains.natural_frequency", 1.5 * omega)]
    settings = {"reference": "hold", "duration": 1.8}
    smooth, instant = (
        _live_run("joint-pd", change, **settings, **{"live.ramp_time": ramp})
        for ramp in (0.5, STEP)
    )
    _assert_ramped(smooth, instant, _live_run("joint-pd", [], **settings), since=1.2)


def test_a_tare_in_contact_moves_the_reading_smoothly_and_not_the_commanded_force():
    """A tare at 1.5 s in contact (10 N): the commanded force stays 10 N; the
    reading falls to about 0 N through the smoothing filter (no step larger
    than its peak share w T / e of the 10 N); the loop then presses 10 N
    more. 7.46 feeds the reading forward, so its torques follow the
    reading's rate: their largest step is under a tenth of the same tare's
    made within a step (0.05 against 0.74 N m on arm6)."""
    result = _live_run("force-direct", [(1.5, "tare", 1.0)], duration=3.0)
    desired = result.along_normal(result.force_desired)
    after = result.t > 1.5
    assert np.all(desired[result.t > 1.4] == 10.0)
    measured = result.along_normal(result.force_measured)
    share = SETTLING / 0.5 / math.e * STEP
    assert np.abs(np.diff(measured[after])).max() < 1.05 * share * 10.0 + 0.02
    assert result.force_normal[-1] == pytest.approx(20.0, abs=0.3)
    instant = _live_run(
        "force-direct", [(1.5, "tare", 1.0)], duration=1.6, **{"live.ramp_time": STEP}
    )
    steps = np.abs(np.diff(result.actuation, axis=0))[after[1:]].max()
    jump = np.abs(np.diff(instant.actuation, axis=0))[instant.t[1:] > 1.5].max()
    assert steps < 0.1 * jump, (steps, jump)


def test_the_deadband_is_a_play_of_its_half_width():
    """ForceDeadband: the error the admittance sees, e', holds while the
    measured error e moves within +-w of it, then follows e at w behind
    (e' = clip(e'_prev, e - w, e + w)); the force it passes is f_r - e'."""
    from pydrake.systems.analysis import Simulator

    from drake_control import ForceDeadband

    band = ForceDeadband(1, 0.5, period=STEP)
    simulator = Simulator(band)
    context = simulator.get_mutable_context()
    band.get_input_port_desired_force().FixValue(context, [0.0])
    simulator.Initialize()
    played = []
    for k, error in enumerate((0.3, -0.4, 0.9, 0.6, 0.2, -0.6)):  # e = f_r - f, f_r = 0
        band.get_input_port_measured_force().FixValue(context, [-error])
        played.append(-band.get_output_port().Eval(context)[0])
        simulator.AdvanceTo((k + 1) * STEP)  # the step's update holds e'
    np.testing.assert_allclose(played, [0.0, 0.0, 0.4, 0.4, 0.4, -0.1], atol=1e-15)


def _resting(deadband):
    """force-direct on arm6 with no force reference (no approach) for 2 s and a
    sensor biased by 0.3 N on each force axis of its frame."""
    return simulate(
        load_scenario(
            "force-direct",
            duration=2.0,
            force_reference=0.0,
            **{"sensor.bias": [0.0, 0.0, 0.0, 0.3, 0.3, 0.3], "force.deadband": deadband},
        )
    )


def test_the_deadband_keeps_a_biased_sensor_from_moving_the_arm_at_rest():
    """Without a band the admittance integrates the bias: the tool drifts at
    about the bias over F_c (0.3 N / 33 N s/m, 9 mm/s along the normal); with
    a band of 1 N it does not move over the second second (within 1 um; the
    bias's feedforward through 7.46 bends the arm by a constant 0.1 mm)."""
    for band, least, most in ((0.0, 5e-3, np.inf), (1.0, 0.0, 1e-6)):
        result = _resting(band)
        late = result.t >= 1.0
        moved = np.abs(result.x[late, :3] - result.x[late][0, :3]).max()
        assert least <= moved < most, (band, moved)


def test_the_live_slide_goes_at_the_slider_speed_back_and_forth_on_its_stroke():
    """force-parallel's live slide: x_d = x_0 + d L sin(phi), phi' = v / L, so
    the logged x_d gives back v = s' / cos(phi) (finite differences: within
    0.5 %): the default 5 cm/s after the rise, the slider's 8 cm/s once its
    change (at 3 s) has settled; s stays within the stroke L."""
    from drake_control.scenarios.builder import LIVE_STROKE

    result = _live_run("force-parallel", [(3.0, "motion.slide_speed", 0.08)], duration=4.5)
    config = resolve(load_scenario("force-parallel"))
    d = np.array([0, 1, 0, 0, 0, 0], float)  # arm6's slide direction (its setup's)
    s = (result.x_desired - result.x_desired[0]) @ d
    assert np.abs(s).max() <= LIVE_STROKE + 1e-12
    rate = np.gradient(s, result.t)
    speed = np.abs(rate) / np.sqrt(1.0 - (s / LIVE_STROKE) ** 2)  # |cos(phi)|
    for start, end, v in ((2.1, 2.9, 0.05), (3.6, 4.4, 0.08)):
        window = (result.t > start) & (result.t < end)
        np.testing.assert_allclose(speed[window], v, rtol=5e-3)
    assert config.reference == "slide"


def test_a_logged_session_replays_bit_for_bit(new_reference, tmp_path):
    """The CSV's live columns (at 17 digits) give back the schedule: the replay's
    states, actuation and forces equal the session's exactly."""
    path = tmp_path / "session.csv"
    write_csv(new_reference, path)
    config = load_scenario("force-direct", duration=3.0)
    replay = simulate(build_scenario(config, inputs=InputSchedule.from_csv(path)))
    for name in ("q", "v", "actuation", "force_contact", "force_measured"):
        assert np.array_equal(getattr(replay, name), getattr(new_reference, name)), name


def test_an_inputs_file_without_live_columns_is_refused(tmp_path):
    path = tmp_path / "plain.csv"
    write_csv(simulate(load_scenario("joint-pd", duration=0.01)), path)
    with pytest.raises(InputError, match="no 't \\[s\\]' and 'live_<key> \\[unit\\]' columns"):
        InputSchedule.from_csv(path)


def test_the_smoothing_filter_settles_within_two_percent_over_its_time_without_a_step():
    """Its step response 1 - (1 + w t) e^(-w t) (critically damped, w = SETTLING /
    T_s) is exact at every step and within 2 % at T_s; its rate starts at 0."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

    builder = DiagramBuilder()
    smooth = builder.AddSystem(smoothing_filter(np.zeros(1), 0.5, STEP))
    one = builder.AddSystem(ConstantVectorSource([1.0]))
    log = builder.AddSystem(VectorLogSink(2, STEP))
    builder.Connect(one.get_output_port(), smooth.get_input_port())
    builder.Connect(smooth.get_output_port(), log.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.5)
    data = log.FindLog(simulator.get_context()).data()
    t = log.FindLog(simulator.get_context()).sample_times()
    w = SETTLING / 0.5
    # The logged output at t is the state after the steps before t.
    np.testing.assert_allclose(data[0], 1 - (1 + w * t) * np.exp(-w * t), atol=1e-12)
    assert 0.98 <= data[0, -1] <= 1.0
    assert data[1, 0] == 0.0 and np.abs(np.diff(data[0])).max() < w / math.e * STEP * 1.001


# --------------------------------------------------------------------------
# A session in MeshCat: sliders set while the loop runs, and the buttons in
# a real browser


def _meshcat():
    from pydrake.geometry import Meshcat

    return Meshcat()


def _session(name, moves, **overrides):
    """`name` on arm6 at real time in MeshCat; while it runs, `moves` {t:
    (key, value)} set the sliders (Meshcat.SetSliderValue, as a browser
    sends them) at those simulated times. Returns the Result and the keys."""
    from drake_control.live.controls import MeshcatControls
    from drake_control.live.session import LiveSession

    meshcat = _meshcat()
    session = LiveSession(load_scenario(name, **overrides), meshcat)
    keys = session.scenario.live.keys

    def progress(t, duration, rate):
        key, value = moves.get(round(t, 6), (None, None))
        if key is not None:
            meshcat.SetSliderValue(MeshcatControls.slider(keys[key]), value)

    return session.run(progress=progress), keys


@pytest.fixture(scope="module")
def slider_session(tmp_path_factory):
    """force-direct for 3 s, its force reference slider at 20 N from t = 1 s
    and the natural frequency's up by half from t = 2 s. Returns the Result,
    its CSV and the frequency."""
    omega = resolve(load_scenario("force-direct")).gains.natural_frequency
    moves = {1.0: ("force_reference", 20.0), 2.0: ("gains.natural_frequency", 1.5 * omega)}
    result, _ = _session("force-direct", moves, duration=3.0)
    path = tmp_path_factory.mktemp("live") / "session.csv"
    write_csv(result, path)
    return result, path, omega


def test_the_sliders_reach_the_loop_at_the_next_poll_and_the_force_follows(slider_session):
    """Each slider's value is applied at the poll at its time (the log shows it
    from the step after), and the wall's force reaches the new 20 N within
    0.05 N by the end (1.6 s after the rise)."""
    result, _, omega = slider_session
    assert result.t[-1] == pytest.approx(3.0)
    for column, value, t in (
        ("live_force_reference [N]", 20.0, 1.0),
        ("live_gains.natural_frequency [rad/s]", 1.5 * omega, 2.0),
    ):
        first = result.t[np.argmax(result.live[column] == value)]
        assert first == pytest.approx(t + STEP, abs=1e-9), column
    assert np.abs(result.force_normal[result.t > 2.9] - 20.0).max() < 0.05


def test_a_gain_change_from_the_slider_is_ramped(tmp_path):
    """joint-pd holding against gravity (a steady error), its natural
    frequency slider up by half at 1 s: against the same session replayed
    without the change and with it made within a step (`_assert_ramped`)."""
    omega = resolve(load_scenario("joint-pd")).gains.natural_frequency
    settings = {"reference": "hold", "duration": 1.6}
    result, _ = _session("joint-pd", {1.0: ("gains.natural_frequency", 1.5 * omega)}, **settings)
    path = tmp_path / "gains.csv"
    write_csv(result, path)
    plain = simulate(
        build_scenario(load_scenario("joint-pd", **settings), inputs=InputSchedule([]))
    )
    instant = load_scenario("joint-pd", **settings, **{"live.ramp_time": STEP})
    instant = simulate(build_scenario(instant, inputs=InputSchedule.from_csv(path)))
    _assert_ramped(result, instant, plain, since=1.0)


def test_a_live_session_replays_bit_for_bit(slider_session):
    """`run --inputs` on the session's CSV: the same states, torques and forces."""
    result, path, _ = slider_session
    replay_csv = path.with_name("replay.csv")
    from drake_control.cli import main

    argv = ["run", "force-direct", "--duration", "3", "--no-meshcat", "--quiet"]
    assert main([*argv, "--inputs", str(path), "--csv", str(replay_csv)]) == 0
    logged = np.loadtxt(path, delimiter=",", skiprows=1)
    replayed = np.loadtxt(replay_csv, delimiter=",", skiprows=1)
    header = path.read_text().splitlines()[0].split(",")
    exact = [i for i, name in enumerate(header) if not name.startswith("q_desired")]
    # q_desired is the logged pose's inverse kinematics, solved after the run
    np.testing.assert_array_equal(replayed[: len(logged), exact], logged[:, exact])


def test_the_live_command_runs_its_duration_without_a_terminal_and_says_how_to_replay(
    tmp_path, capsys
):
    """`drake-control live` with --duration (stdin is no terminal under pytest)
    runs that long at real time, writes the CSV with its live columns and
    prints the replay command; a replay of a CSV from another scenario is
    refused in one line naming the inputs it does not have."""
    from drake_control.cli import main

    path = tmp_path / "live.csv"
    argv = ["live", "force-direct", "--duration", "0.3", "--quiet", "--csv", str(path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "MeshCat: http://" in out and f"--inputs {path}" in out
    header = path.read_text().splitlines()[0]
    assert "live_force_reference [N]" in header and "live_tare [count]" in header
    assert main(["run", "joint-pd", "--no-meshcat", "--quiet", "--inputs", str(path)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1, error
    assert "unknown live input 'force" in error and "valid inputs: gains.natural_frequency" in error


CLICK = """(() => {
  const row = Array.from(document.querySelectorAll('li.cr.function')).find(
    e => e.querySelector('.property-name').textContent === %r);
  row.querySelector('.property-name').click();
  return true;
})()"""
"""Clicks a MeshCat button by its name, as a person does (dat.GUI's row)."""


def test_the_live_page_has_the_sliders_and_buttons_and_its_stop_ends_the_run():
    """Chromium on a live session's page: every live input has its slider and
    the session its buttons; pause holds the simulated clock while the page
    waits, resume lets it go on, reset starts the run over (the Result holds
    the run since), tare is logged as applied, stop ends the run."""
    import tempfile
    import threading
    import time

    from test_browser import DevToolsPipe, Page, _chromium

    from drake_control.live.controls import PAUSE, RESET, STOP, TARE_BUTTON, MeshcatControls
    from drake_control.live.session import LiveSession

    chromium = _chromium()
    meshcat = _meshcat()
    session = LiveSession(load_scenario("force-parallel", duration=60.0), meshcat)
    names = [
        MeshcatControls.slider(key)
        for key in session.scenario.live.keys.values()
        if key.key != "tare"
    ]
    seen, errors = {}, []
    context, url = session.simulator.get_context(), meshcat.web_url()

    def until(condition, timeout=30.0):
        """Waits (wall time) for `condition`; returns the simulated time then."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"the session never got there (t = {context.get_time()})")
            time.sleep(0.05)
        return context.get_time()

    def stands_still():
        before = context.get_time()
        time.sleep(0.3)
        return context.get_time() == before

    def drive():  # the browser, beside the session (MeshCat stays on this thread)
        try:
            with tempfile.TemporaryDirectory() as folder:
                browser = DevToolsPipe(chromium, url, folder, time.monotonic() + 180)
                try:
                    page = Page(browser)
                    page.wait_for(f"document.body.innerText.includes({STOP!r})", "the buttons")
                    seen["text"] = page.evaluate("document.body.innerText")
                    until(lambda: context.get_time() > 0.2)
                    page.evaluate(CLICK % PAUSE)
                    until(stands_still)  # the click reaches the session between chunks
                    held = context.get_time()
                    time.sleep(1.0)
                    seen["paused"] = (held, context.get_time())
                    page.evaluate(CLICK % PAUSE)
                    seen["resumed"] = until(lambda: context.get_time() > held + 0.5)
                    page.evaluate(CLICK % RESET)
                    until(lambda: context.get_time() < seen["resumed"])
                    clicked = context.get_time()
                    page.evaluate(CLICK % TARE_BUTTON)
                    seen["stopped"] = until(lambda: context.get_time() > clicked + 0.1)
                    page.evaluate(CLICK % STOP)
                finally:
                    browser.close()
        except BaseException as error:  # reported by the test's thread
            errors.append(error)

    thread = threading.Thread(target=drive, daemon=True)
    thread.start()
    result = session.run()
    thread.join(30)
    assert not errors, errors
    for name in [*names, TARE_BUTTON, PAUSE, RESET, STOP]:
        assert name in seen["text"], name
    held, later = seen["paused"]
    assert later == held, "the clock moved while paused"
    assert seen["resumed"] > held, "resume must let the clock go on"
    assert session.resets == 1 and result.t[0] == 0.0
    assert seen["stopped"] < seen["resumed"], "reset must take the clock back to 0"
    assert result.t[-1] < seen["stopped"] + 1.0, "the Result holds the run since the reset"
    assert result.t[-1] < 30.0, "stop must end the run"
    assert result.live["live_tare [count]"][-1] == 1.0, "the tare, as applied"


def test_ctrl_c_ends_a_live_session_as_stop_does_and_keeps_its_log(tmp_path):
    """SIGINT to `drake-control live` (Ctrl-C on a terminal): the session ends,
    exit 0, the metrics are printed and the CSV of the run so far written."""
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "interrupted.csv"
    argv = ["live", "force-direct", "--duration", "60", "--csv", str(path)]
    process = subprocess.Popen(
        [sys.executable, "-m", "drake_control.cli", *argv],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while "Live:" not in (line := process.stdout.readline()):
            assert line and time.monotonic() < deadline, "the session never started"
        time.sleep(2.0)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=120)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert "steady_contact_force_N" in out and path.exists()
    t = np.loadtxt(path, delimiter=",", skiprows=1, usecols=0)
    assert 0.5 < t[-1] < 60.0, "the run so far, not the whole duration"
