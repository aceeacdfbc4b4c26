"""The master: configuration checks, the order of the algorithm, observers and failures."""

from __future__ import annotations

import math

import pytest

from cosim.master.execution import ConfigurationError, Connection, Execution, ExecutionError


class Integrator:
    """A simulator block: x' = u, outputs x. Records the calls it gets."""

    inputs = {"u": "m/s"}
    outputs = {"x": "m"}

    def __init__(self, name="sim", calls=None):
        self.name, self.x, self.calls = name, 0.0, calls if calls is not None else []

    def read(self, t):
        self.calls.append(("read", self.name, t))
        return {"x": self.x}

    def advance(self, t, h, inputs):
        self.calls.append(("advance", self.name, t, inputs["u"]))
        self.x += h * inputs["u"]


class Gain:
    """A sampled block: y = gain * u."""

    inputs = {"u": "m"}
    outputs = {"y": "m/s"}

    def __init__(self, name, gain=-1.0, calls=None, fail_at=None, value=None):
        self.name, self.gain, self.calls, self.fail_at, self.value = name, gain, calls, fail_at, value

    def step(self, k, t, inputs):
        if self.calls is not None:
            self.calls.append(("step", self.name, t))
        if k == self.fail_at:
            if self.value is None:
                raise RuntimeError("boom")
            return {"y": self.value}
        return {"y": self.gain * inputs["u"]}


class Recorder:
    def __init__(self):
        self.seen, self.stopped = [], "not stopped"

    def start(self, execution):
        self.execution = execution

    def observe(self, k, t, signals):
        self.seen.append((k, t, {name: dict(record) for name, record in signals.items()}))

    def stop(self, error):
        self.stopped = error


def loop(calls=None, **gain):
    sim = Integrator(calls=calls)
    ctrl = Gain("ctrl", calls=calls, **gain)
    return [sim, ctrl], [Connection.parse("sim.x -> ctrl.u"), Connection.parse("ctrl.y -> sim.u")]


def test_algorithm_order_and_time_from_the_step_count():
    calls = []
    blocks, connections = loop(calls)
    Execution(blocks, connections, step_size=0.1, stop_time=0.3).run()
    assert calls == [
        ("read", "sim", 0.0), ("step", "ctrl", 0.0), ("advance", "sim", 0.0, -0.0),
        ("read", "sim", 0.1), ("step", "ctrl", 0.1), ("advance", "sim", 0.1, -0.0),
        ("read", "sim", 0.2), ("step", "ctrl", 0.2), ("advance", "sim", 0.2, -0.0),
        ("read", "sim", 3 * 0.1), ("step", "ctrl", 3 * 0.1),  # no advance after the last step
    ]


def test_observers_see_every_input_and_output_at_every_step():
    blocks, connections = loop()
    blocks[0].x = 1.0
    recorder = Recorder()
    Execution(blocks, connections, step_size=0.5, stop_time=1.0, observers=[recorder]).run()
    assert [k for k, _, _ in recorder.seen] == [0, 1, 2]
    k, t, signals = recorder.seen[1]
    assert t == 0.5
    assert signals["sim"] == {"t": 0.5, "x": 0.5, "u": -0.5}
    assert signals["ctrl"] == {"t": 0.5, "u": 0.5, "y": -0.5}
    assert recorder.stopped is None


def test_sampled_blocks_run_in_dependency_order():
    calls = []
    sim = Integrator(calls=calls)
    first, second = Gain("first", calls=calls), Gain("second", calls=calls)
    connections = [Connection.parse(c) for c in ("sim.x -> first.u", "first.y -> second.u", "second.y -> sim.u")]
    Execution([sim, second, first], connections, step_size=1.0, stop_time=1.0).run()
    assert [c[1] for c in calls if c[0] == "step"] == ["first", "second", "first", "second"]


@pytest.mark.parametrize(
    "connections, message",
    [
        (["sim.x -> nobody.u"], "no block named 'nobody'"),
        (["sim.nothing -> ctrl.u"], "has no output 'nothing'"),
        (["sim.x -> ctrl.y"], "has no input 'y'"),
        (["sim.x -> ctrl.u", "ctrl.y -> sim.u", "sim.x -> ctrl.u"], "already connected"),
        (["sim.x -> ctrl.u"], "input sim.u is not connected"),
    ],
)
def test_configuration_errors(connections, message):
    blocks, _ = loop()
    with pytest.raises(ConfigurationError, match=message):
        Execution(blocks, [Connection.parse(c) for c in connections])


def test_malformed_connection():
    with pytest.raises(ConfigurationError, match="not of the form"):
        Connection.parse("sim.x => ctrl.u")


def test_algebraic_loop_is_refused():
    a, b = Gain("a"), Gain("b")
    with pytest.raises(ConfigurationError, match="algebraic loop"):
        Execution([a, b], [Connection.parse("a.y -> b.u"), Connection.parse("b.y -> a.u")])


def test_stop_time_must_be_a_multiple_of_the_step():
    blocks, connections = loop()
    with pytest.raises(ConfigurationError, match="multiple"):
        Execution(blocks, connections, step_size=0.3, stop_time=1.0)


def test_an_exception_stops_the_run_naming_block_and_time():
    blocks, connections = loop(fail_at=7)
    recorder = Recorder()
    with pytest.raises(ExecutionError) as caught:
        Execution(blocks, connections, step_size=0.1, stop_time=1.0, observers=[recorder]).run()
    assert "block ctrl" in str(caught.value) and "t = 0.70 s" in str(caught.value) and "boom" in str(caught.value)
    assert caught.value.block == "ctrl" and caught.value.t == pytest.approx(0.7)
    assert recorder.stopped == str(caught.value)
    assert len(recorder.seen) == 7  # steps 0..6 were observed


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_non_finite_command_stops_the_run_naming_its_source(value):
    blocks, connections = loop(fail_at=3, value=value)
    with pytest.raises(ExecutionError) as caught:
        Execution(blocks, connections, step_size=0.1, stop_time=1.0).run()
    message = str(caught.value)
    assert "block ctrl, signal y, t = 0.30 s" in message and "non-finite" in message


def test_a_block_that_returns_other_signals_is_refused():
    class Wrong(Gain):
        def step(self, k, t, inputs):
            return {"z": 1.0}

    sim = Integrator()
    with pytest.raises(ExecutionError, match="block ctrl, signal y, t = 0.00 s: outputs missing"):
        Execution([sim, Wrong("ctrl")], [Connection.parse("sim.x -> ctrl.u"), Connection.parse("ctrl.y -> sim.u")]).run()
