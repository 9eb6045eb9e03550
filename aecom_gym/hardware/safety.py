"""Safety layer of the hardware env: command filter, sensor watchdog, torque off.

Everything here is on by default in :class:`~aecom_gym.hardware.env.HardwareAeComEnv`:

* :class:`SafetyFilter` turns the spool take-ups a policy asks for into the servo goals that are
  sent: clamped to the calibrated travel, rate-limited per control tick (a large jump is spread
  over several ticks), and, per tendon, *held then relaxed* while its measured tension is above
  ``tension_max``: the tendon is not wound in further for ``hold_ticks`` ticks, then it pays out
  ``relax_steps`` per tick until the tension falls below ``tension_release``.
* :class:`Watchdog` stops the robot when the sensors go stale: the sensor board's timestamp
  stands still (for ``max_stale_ticks`` ticks or ``max_sample_age_s`` seconds) or the servos miss
  ``max_missed_feedback`` feedback reads in a row.
* :func:`torque_off` switches the servos passive, one acked write per servo, each retried; the
  env calls it on ``close()``, on a safety stop, on any exception and on Ctrl-C.

Units: the filter works in *take-up steps* ``u`` (encoder steps relative to the calibrated
zero, positive = tendon wound in), so it is the same for every mounting direction.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = ["FilterResult", "SafetyConfig", "SafetyFilter", "SafetyStop", "Watchdog", "torque_off"]


class SafetyStop(RuntimeError):
    """The hardware env stopped the robot (torque off). ``reason`` says why."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits of the hardware env (all active by default).

    Attributes:
        max_steps_per_tick: largest change of a servo goal per control tick (steps). None: the
            servo's rated speed (the model's ``servo_max_speed``) over one tick, which is what the
            simulated servos can do, so a policy trained in simulation is not slowed down.
        tension_max: N, a tendon above this is held (no further wind-in), then relaxed.
        tension_release: N, a held tendon returns to the policy's command below this.
        hold_ticks: ticks a tendon above ``tension_max`` is held before it pays out.
        relax_steps: steps per tick a held tendon pays out while still above ``tension_max``.
        tension_abort: N, any tension above this stops the robot (torque off). The arm's
            structure is rated 80 N.
        max_sample_age_s: s, longest host time the board timestamp may stand still.
        max_stale_ticks: consecutive ticks without a new board sample before a stop.
        max_missed_feedback: consecutive ticks without servo feedback (after the bus's own
            retries) before a stop; the missing tick reuses the last feedback.
        torque_limit: servo torque cap written when arming (register 48, 0.1 % of stall).
        torque_off_retries: attempts per servo to switch torque off.
        stop_on_servo_alarm: a servo alarm (overload, overheat, voltage, ...) stops the robot.
    """

    max_steps_per_tick: int | None = None
    tension_max: float = 35.0
    tension_release: float = 30.0
    hold_ticks: int = 2
    relax_steps: int = 8
    tension_abort: float = 60.0
    max_sample_age_s: float = 0.1
    max_stale_ticks: int = 3
    max_missed_feedback: int = 2
    torque_limit: int = 1000
    torque_off_retries: int = 3
    stop_on_servo_alarm: bool = True

    def __post_init__(self):
        if self.max_steps_per_tick is not None and self.max_steps_per_tick < 1:
            raise ValueError(f"max_steps_per_tick must be >= 1, got {self.max_steps_per_tick}")
        if not 0 < self.tension_release <= self.tension_max < self.tension_abort:
            raise ValueError("need 0 < tension_release <= tension_max < tension_abort, got "
                             f"{self.tension_release}, {self.tension_max}, {self.tension_abort}")
        for name in ("hold_ticks", "relax_steps", "max_stale_ticks", "max_missed_feedback",
                     "torque_off_retries"):
            if getattr(self, name) < (1 if name != "hold_ticks" else 0):
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if not self.max_sample_age_s > 0:
            raise ValueError(f"max_sample_age_s must be > 0, got {self.max_sample_age_s}")
        if not 0 < self.torque_limit <= 1000:
            raise ValueError(f"torque_limit must be in 1..1000, got {self.torque_limit}")


@dataclass(frozen=True)
class FilterResult:
    """What the filter made of one request (arrays are per tendon).

    Attributes:
        command: int64, take-up steps to send.
        clamped: the request was outside the calibrated travel.
        rate_limited: the per-tick rate limit shortened the move.
        tension_hold: the tendon is held or relaxing because of its tension.
        events: human-readable safety events of this tick.
    """

    command: np.ndarray
    clamped: np.ndarray
    rate_limited: np.ndarray
    tension_hold: np.ndarray
    events: tuple[str, ...]


_NORMAL, _HOLD, _RELAX = 0, 1, 2


class SafetyFilter:
    """Clamp, rate-limit and tension-guard spool commands, in take-up steps.

    Args:
        config: the limits.
        lower, upper: (n,) calibrated travel in take-up steps.
        max_step: steps per tick (the resolved ``config.max_steps_per_tick``).
    """

    def __init__(self, config: SafetyConfig, lower, upper, max_step: int):
        self.config = config
        self.lower = np.asarray(lower, dtype=np.int64)
        self.upper = np.asarray(upper, dtype=np.int64)
        if self.lower.shape != self.upper.shape or np.any(self.lower >= self.upper):
            raise ValueError(f"bad travel limits {self.lower} .. {self.upper}")
        self.max_step = int(max_step)
        if self.max_step < config.relax_steps:
            raise ValueError(f"the rate limit ({self.max_step} steps/tick) must allow the "
                             f"relax rate ({config.relax_steps} steps/tick)")
        self.reset(np.clip(0, self.lower, self.upper))

    def reset(self, present) -> None:
        """Start from the present take-up (steps): the first command moves from there."""
        n = self.lower.size
        self.last = np.clip(np.rint(np.asarray(present, float)).astype(np.int64) * np.ones(
            n, np.int64), self.lower, self.upper)
        self._mode = np.full(n, _NORMAL)
        self._held = np.zeros(n, dtype=np.int64)
        self._hold_at = self.last.copy()

    def __call__(self, desired, tensions) -> FilterResult:
        """The command for this tick.

        Args:
            desired: (n,) take-up steps the policy asks for (float; rounded here).
            tensions: (n,) N, the latest measured tensions.
        """
        c = self.config
        want = np.rint(np.asarray(desired, dtype=float)).astype(np.int64)
        clamped = (want < self.lower) | (want > self.upper)
        want = np.clip(want, self.lower, self.upper)
        move = np.clip(want - self.last, -self.max_step, self.max_step)
        rate_limited = move != want - self.last
        cmd = self.last + move
        events = []
        t = np.asarray(tensions, dtype=float)
        for i in range(cmd.size):
            if t[i] > c.tension_max:
                if self._mode[i] == _NORMAL:
                    self._mode[i], self._held[i], self._hold_at[i] = _HOLD, 0, self.last[i]
                    events.append(f"tendon {i + 1}: {t[i]:.1f} N > {c.tension_max:g} N, hold")
                elif self._mode[i] == _HOLD:
                    self._held[i] += 1
                    if self._held[i] >= c.hold_ticks:
                        self._mode[i] = _RELAX
                        events.append(f"tendon {i + 1}: still {t[i]:.1f} N, relax")
                if self._mode[i] == _RELAX:
                    self._hold_at[i] -= c.relax_steps
            elif self._mode[i] != _NORMAL and t[i] < c.tension_release:
                self._mode[i] = _NORMAL
                events.append(f"tendon {i + 1}: {t[i]:.1f} N, released")
            if self._mode[i] != _NORMAL:
                cmd[i] = min(cmd[i], self._hold_at[i])
        cmd = np.clip(cmd, self.lower, self.upper)
        self._hold_at = np.maximum(self._hold_at, self.lower)
        self.last = cmd
        return FilterResult(cmd.copy(), clamped, rate_limited, self._mode != _NORMAL,
                            tuple(events))


class Watchdog:
    """Stale-sensor detection: raises :class:`SafetyStop` when a sensor goes quiet."""

    def __init__(self, config: SafetyConfig):
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._last_ts: int | None = None
        self._last_advance_s = 0.0
        self._stale_ticks = 0
        self._missed = 0

    def board_sample(self, timestamp_us: int, now_s: float) -> None:
        """Check one board sample's timestamp (board time) at host time ``now_s``."""
        c = self.config
        if self._last_ts is None or timestamp_us != self._last_ts:
            self._last_ts, self._last_advance_s, self._stale_ticks = timestamp_us, now_s, 0
            return
        self._stale_ticks += 1
        age = now_s - self._last_advance_s
        if self._stale_ticks >= c.max_stale_ticks or age > c.max_sample_age_s:
            raise SafetyStop(f"sensor board stale: timestamp {timestamp_us} us unchanged for "
                             f"{self._stale_ticks} ticks ({age * 1e3:.0f} ms)")

    def feedback_ok(self) -> None:
        self._missed = 0

    def feedback_missed(self, error: BaseException) -> None:
        """A feedback read failed (after the bus's retries); stops after too many in a row."""
        self._missed += 1
        if self._missed >= self.config.max_missed_feedback:
            raise SafetyStop(f"servo feedback missing for {self._missed} ticks ({error})")


def torque_off(bus, servo_ids: Iterable[int], retries: int = 3) -> list[int]:
    """Switch every servo's torque off (acked write per servo, up to ``retries`` attempts each).

    Never raises for a communication error: it tries every servo and returns the IDs that never
    acknowledged (empty when all are off).
    """
    failed = []
    for servo_id in servo_ids:
        for _ in range(max(1, retries)):
            try:
                bus.write_register(servo_id, "torque_enable", 0)
                break
            except Exception:  # noqa: BLE001 - keep going: the other servos must go off too
                continue
        else:
            failed.append(servo_id)
    return failed
