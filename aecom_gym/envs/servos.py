"""The simulated tendon servos' tick, as a kernel: the bus delay queue and the speed limit.

``SimPlant.control_tick`` calls ``servo_tick`` once per flight tick for all worlds.
"""

from __future__ import annotations

from aecom_gym.kernels import kernel
from aecom_gym.tendons import slew


@kernel
def servo_tick(goal, queue, max_delay, delay, max_step, ctrl, actuators):
    """Slew each world's servo goals toward the command it sent ``delay`` control steps ago,
    and hand them to the position actuators.

    Args:
        goal: (N, 4) m of take-up, the goals the servos hold; updated in place.
        queue: (N, slots, 4) m, the commands on the bus, the newest last.
        max_delay: slots - 1; world n's command is ``queue[n, max_delay - delay[n]]``.
        delay: (N,) int, each world's bus delay in control steps.
        max_step: (N, 4) m, the most a goal moves in one tick (speed limit x tick).
        ctrl: (N, nu) MuJoCo controls; the ``actuators`` (4,) columns get the goals.
    """
    for n in range(goal.shape[0]):
        slot = max_delay - delay[n]
        for i in range(goal.shape[1]):
            g = slew(goal[n, i], queue[n, slot, i], max_step[n, i])
            goal[n, i] = g
            ctrl[n, actuators[i]] = g
