"""What the library's systems share: weakly held port callbacks, validated
gains, the finiteness check of a result and the state input loaded into a
model context."""

from __future__ import annotations

import math
import weakref

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, InputPort, LeafSystem, PortDataType

from drake_control.errors import InputError


def weak_callback(method):
    """Returns a system's bound `method(context, value)` as a callback that holds
    the system weakly: for ``Declare*OutputPort`` (value: the output) and
    ``Declare*UpdateEvent`` (value: the state).

    A bound method would keep the system alive from its own C++ side, a
    cycle that the garbage collector cannot see in pydrake 1.51: the system
    and its diagram would never be freed. This works around the upstream
    bug https://github.com/RobotLocomotion/drake/issues/24162 (callbacks
    wrapped in C++; the output-port case fixed in drake 1.56 by
    https://github.com/RobotLocomotion/drake/pull/24852, the events' by
    https://github.com/RobotLocomotion/drake/pull/24117).
    """
    function, system = method.__func__, weakref.ref(method.__self__)

    def callback(context, value):
        return function(system(), context, value)

    return callback


def as_gain(name: str, value, size: int) -> np.ndarray:
    """Returns `value` (a scalar or `size` numbers) as a vector of `size` gains.

    Raises ValueError, naming `name`, for a wrong size, a negative or a
    non-finite entry.
    """
    gain = np.array(value, dtype=float).reshape(-1)
    if gain.size == 1:
        gain = np.full(size, gain[0])
    if gain.shape != (size,):
        raise InputError(
            f"{name} must be a scalar or {size} numbers, got {np.asarray(value).size}: {value!r}"
        )
    if not np.all(np.isfinite(gain)):
        raise InputError(f"{name} must be finite, got {gain.tolist()}")
    if np.any(gain < 0):
        raise InputError(f"{name} must be >= 0, got {gain.tolist()}")
    return gain


def check_positive(name: str, value, size: int) -> np.ndarray:
    """Like `as_gain`, but every entry must be > 0."""
    vector = as_gain(name, value, size)
    if np.any(vector <= 0):
        raise InputError(f"{name} must be > 0, got {vector.tolist()}")
    return vector


def all_finite(*vectors: np.ndarray) -> bool:
    """True if every entry of the 1-D `vectors` is finite.

    One dot product per vector (a NaN or an infinity makes it non-finite);
    only if that overflows is the exact, slower test made. This is the
    check the controllers make on every evaluation.
    """
    for vector in vectors:
        if not math.isfinite(vector.dot(vector)) and not np.isfinite(vector).all():
            return False
    return True


def raise_for_non_finite_inputs(system: LeafSystem, context: Context):
    """Raises ValueError naming `system` and its first vector input port that is not finite."""
    for i in range(system.num_input_ports()):
        port = system.get_input_port(i)
        if port.get_data_type() != PortDataType.kVectorValued or not port.HasValue(context):
            continue
        value = port.Eval(context)
        if not np.isfinite(value).all():
            raise InputError(
                f"{system.get_name()}: input port '{port.get_name()}' is not finite: "
                f"{np.asarray(value).tolist()}"
            )


def check_finite(system: LeafSystem, context: Context, what: str, compute, *args):
    """Returns compute(*args) if it is finite; else raises ValueError saying why.

    One check of the result per evaluation, instead of one per input: only
    when the result is not finite (or the linear algebra failed on it) are
    the inputs searched for the non-finite one, which the error then names.
    """
    try:
        value = compute(*args)
        if math.isfinite(value.dot(value)) or all_finite(value):  # all_finite's test, inline
            return value
    except np.linalg.LinAlgError:
        pass
    raise_non_finite(system, context, what)


def raise_non_finite(system: LeafSystem, context: Context, what: str):
    """Raises ValueError naming the non-finite input port of `system`, or if
    every input is finite, saying that `what` (its result) is not."""
    raise_for_non_finite_inputs(system, context)
    raise InputError(f"{system.get_name()}: {what} is not finite although every input is")


def eval_state_into(
    system: LeafSystem,
    context: Context,
    port: InputPort,
    model: MultibodyPlant,
    model_context: Context,
    continuous: bool,
) -> np.ndarray:
    """Returns x = [q; v] of `system`'s input `port`, set into `model_context`.

    A non-finite x is set too (it makes the result non-finite, which the
    result's check reports), except into a discrete model, whose
    SetPositionsAndVelocities would abort the process on it: then it raises
    the ValueError naming the port. `continuous` says whether `model` is
    (the caller asks it once, not every step).
    """
    x = port.Eval(context)
    if continuous:  # [q; v] is the whole state of a continuous model
        model_context.SetContinuousState(x)
    else:
        if not all_finite(x):
            raise_for_non_finite_inputs(system, context)
        model.SetPositionsAndVelocities(model_context, x)
    return x
