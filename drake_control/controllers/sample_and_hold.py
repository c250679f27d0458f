"""A digital controller's output stage: sample and hold, without latency."""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, Context, InputPort, LeafSystem

from drake_control._systems import check_positive, weak_callback


class SampleAndHold(LeafSystem):
    """A digital controller's output stage: samples its input every `period` and holds it.

    At a sample time t_j = j P the output is the input itself (the value
    computed from the state at t_j), held until t_j+1: a sampled-data
    controller without latency. Drake's ``ZeroOrderHold`` changes its output
    only after the events at t_j, which a discrete plant stepping at t_j
    does not see: it would add one plant step of latency (and with
    ``period`` equal to the plant's step, differ from no hold at all). The
    held value is numeric discrete state.

    .. pydrake_system::

        name: SampleAndHold
        input_ports:
        - u
        output_ports:
        - y

    Args:
        period: the sampling period P [s], > 0.
        size: the size of the vector.
    """

    def __init__(self, period: float, size: int):
        super().__init__()
        self.period = float(check_positive("period", period, 1)[0])
        self._input = self.DeclareVectorInputPort("u", size)
        self._held = self.DeclareDiscreteState(size)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, weak_callback(self._Sample))
        self._output = self.DeclareVectorOutputPort(
            "y",
            size,
            weak_callback(self._CalcOutput),
            prerequisites_of_calc={self.all_sources_ticket()},
        )

    def get_input_port(self) -> InputPort:
        return self._input

    def get_output_port(self):
        return self._output

    def _is_sample_time(self, t: float) -> bool:
        return abs(t - round(t / self.period) * self.period) <= 1e-9 * max(1.0, t)

    def _CalcOutput(self, context: Context, output: BasicVector):
        if self._is_sample_time(context.get_time()):
            output.SetFromVector(self._input.Eval(context))
        else:
            output.SetFromVector(context.get_discrete_state(self._held).get_value())

    def _Sample(self, context: Context, discrete_state):
        discrete_state.set_value(self._held, self._input.Eval(context))
