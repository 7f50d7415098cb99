"""Exact, lazily evaluated motion under piecewise-constant commands.

A fake device does not run a thread that integrates its state every few
milliseconds; it records *knots* -- "from time t, starting in state s, apply
command c until time u, then hold" -- and evaluates the state at any time in
closed form when asked. That gives exact unicycle integration between
commands, deadlines that stop motion at the deadline itself (not at the next
call), no dependence on how often the caller polls, and the recent past for
free, which is what a 'slow' (lagging) feedback fault needs.

A model supplies the physics of one mechanism: :class:`UnicycleModel` for a
differential base commanded by twist, :class:`ServoModel` for position-controlled
joints moving at their maximum speed towards a target.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Protocol, Sequence

from ..types import wrap_angle

State = tuple[float, ...]
Command = tuple[float, ...]


class Model(Protocol):
    """The physics a :class:`Track` integrates."""

    def advance(self, state: State, command: Command, dt: float) -> State:
        """State after applying ``command`` for ``dt`` >= 0 seconds from ``state``."""

    def rates(self, state: State, command: Command) -> tuple[float, ...]:
        """Velocities while ``command`` is in force in ``state``."""

    def rest_rates(self) -> tuple[float, ...]:
        """Velocities when no command is in force."""

    def idle(self, state: State) -> Command:
        """A command that keeps ``state`` where it is."""

    def moving(self, state: State, command: Command) -> bool:
        """Would ``command`` move the mechanism away from ``state``?"""

    def progress(self, a: State, b: State) -> float:
        """A distance between two states, for 'is it moving at all' checks."""


class UnicycleModel:
    """Differential-drive kinematics: state (x, y, theta), command (linear, angular)."""

    #: speeds below this (m/s, rad/s) count as "commanded to stand still"
    STILL = 1e-3

    def advance(self, state: State, command: Command, dt: float) -> State:
        x, y, th = state
        v, w = command
        if abs(w * dt) < 1e-9:
            # straight line; the midpoint heading keeps the tiny rotation exact to 2nd order
            mid = th + 0.5 * w * dt
            return (x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), wrap_angle(th + w * dt))
        th2 = th + w * dt
        r = v / w
        return (x + r * (math.sin(th2) - math.sin(th)),
                y - r * (math.cos(th2) - math.cos(th)),
                wrap_angle(th2))

    def rates(self, state: State, command: Command) -> tuple[float, ...]:
        return (float(command[0]), float(command[1]))

    def rest_rates(self) -> tuple[float, ...]:
        return (0.0, 0.0)

    def idle(self, state: State) -> Command:
        return (0.0, 0.0)

    def moving(self, state: State, command: Command) -> bool:
        return abs(command[0]) > self.STILL or abs(command[1]) > self.STILL

    def progress(self, a: State, b: State) -> float:
        return math.hypot(b[0] - a[0], b[1] - a[1]) + abs(wrap_angle(b[2] - a[2]))


class ServoModel:
    """Position servos that slew at their own maximum speed straight to their target."""

    #: a joint within this of its target (rad or m) has arrived
    ARRIVED = 1e-4

    def __init__(self, speeds: Sequence[float]) -> None:
        self.speeds = tuple(float(s) for s in speeds)

    def advance(self, state: State, command: Command, dt: float) -> State:
        out = []
        for p, g, v in zip(state, command, self.speeds):
            step = v * dt
            out.append(p + min(max(g - p, -step), step))
        return tuple(out)

    def rates(self, state: State, command: Command) -> tuple[float, ...]:
        return tuple(math.copysign(v, g - p) if abs(g - p) > 1e-12 else 0.0
                     for p, g, v in zip(state, command, self.speeds))

    def rest_rates(self) -> tuple[float, ...]:
        return tuple(0.0 for _ in self.speeds)

    def idle(self, state: State) -> Command:
        return tuple(state)

    def moving(self, state: State, command: Command) -> bool:
        return any(abs(g - p) > self.ARRIVED for p, g in zip(state, command))

    def progress(self, a: State, b: State) -> float:
        return max((abs(y - x) for x, y in zip(a, b)), default=0.0)


@dataclass(frozen=True)
class Knot:
    """From ``t``, starting at ``state``, apply ``command`` until ``until``, then hold."""

    t: float
    state: State
    command: Command
    until: float


class Track:
    """The time history of one mechanism as a list of knots, evaluated on demand."""

    def __init__(self, model: Model, state: State, t: float) -> None:
        self.model = model
        state = tuple(float(s) for s in state)
        self._knots = [Knot(t, state, model.idle(state), t)]
        self._times = [t]

    def _knot_at(self, t: float) -> Knot:
        return self._knots[max(bisect_right(self._times, t) - 1, 0)]

    def state_at(self, t: float) -> State:
        """The state at ``t`` (times before the oldest kept knot read as that knot's state)."""
        k = self._knot_at(t)
        dt = min(t, k.until) - k.t
        return k.state if dt <= 0 else self.model.advance(k.state, k.command, dt)

    def rates_at(self, t: float) -> tuple[float, ...]:
        """Velocities at ``t``: those of the command in force, or rest after its deadline."""
        k = self._knot_at(t)
        if k.t <= t < k.until:
            return self.model.rates(self.state_at(t), k.command)
        return self.model.rest_rates()

    def push(self, t: float, command: Command, until: float) -> None:
        """From ``t`` on, apply ``command`` until ``until``; ``t`` must not precede the last knot."""
        if t < self._times[-1]:
            raise ValueError(f"knot at t={t} precedes the last knot at t={self._times[-1]}")
        self._knots.append(Knot(t, self.state_at(t), tuple(float(c) for c in command), until))
        self._times.append(t)

    def trim(self, keep_from: float) -> None:
        """Forget knots not needed to evaluate times >= ``keep_from`` (bounds memory)."""
        i = bisect_right(self._times, keep_from) - 1
        if i > 32:  # amortise: slicing a list each call would cost more than it saves
            del self._knots[:i]
            del self._times[:i]
