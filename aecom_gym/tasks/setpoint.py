"""The set-point trajectory generator of the ``arm+setpoint`` action mode, shared by both plants.

Like a flight stack's trajectory generator, the reference moves towards the policy's commanded
offset with bounded speed and acceleration, and its velocity is fed forward, so a policy
flipping its command every step cannot demand flips of the UAV. Per axis:
``v_des = clip(gain * (command - offset), +-speed)``, ``|d rate / dt| <= accel``.
"""

from __future__ import annotations

from aecom_gym.kernels import kernel

SETPOINT_SPEED = 0.5  # m/s: a gentle indoor approach speed
SETPOINT_ACCEL = 2.0  # m/s^2: well inside the UAV's thrust margin
SETPOINT_GAIN = 4.0  # 1/s: speed command per m of remaining offset


@kernel
def shape_offset(action, scale, offset, rate, dt) -> None:
    """Advance the shaped offset by one control step of ``dt`` s, in place.

    Args:
        action: (N, >= 3), the policy's set-point channels first; the commanded offset is
            ``scale`` (m) times them.
        offset: (N, 3) m, the shaped offset (updated).
        rate: (N, 3) m/s, its velocity (updated).
    """
    max_change = SETPOINT_ACCEL * dt
    for n in range(offset.shape[0]):
        for i in range(3):
            command = scale * action[n, i]
            v_des = min(max(SETPOINT_GAIN * (command - offset[n, i]), -SETPOINT_SPEED),
                        SETPOINT_SPEED)
            rate[n, i] += min(max(v_des - rate[n, i], -max_change), max_change)
            offset[n, i] += rate[n, i] * dt
