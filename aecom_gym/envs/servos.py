"""The simulated tendon servos' tick, as kernels: the bus delay queue, the speed limit, and the
STS3032's position loop with its dead zone and gear play.

``SimPlant.control_tick`` calls ``servo_tick`` once per flight tick for all worlds. Each tick
hands MuJoCo's position actuator on the spool slider (``assets/aecom.xml``: its ``kp`` is the
servo's loop stiffness, its force range the stall torque over the spool radius) the target it
pulls the spool toward for the tick's physics steps. Coordinates are spool take-up (m), + winds
the tendon in.

What the servo does (``servo_drive``), and why:

* **The loop closes on the output.** The STS3032's 12-bit magnetic encoder reads the output
  shaft: 4096 absolute steps per output turn (an encoder on the motor would count the gear ratio
  times more), and hand-turning an STS servo's output moves its encoder reading by the free play
  (TheRobotStudio/SO-ARM100 issue #134). The spool sits on that shaft, so the encoder reading
  is the spool's position, play or no play: the gear play costs tracking, never sensing.
* **Dead zone** (registers 26/27, default 1 step): while the encoder is within the dead zone of
  the goal the controller does not drive the motor, and the gear train's friction holds the
  output where it stopped (target = the spool's position). Outside it the loop's error is the
  distance beyond the dead zone (target = goal -+ dead zone), so a loaded servo rests one dead
  zone short of its goal, plus its compliance.
* **Gear play** of width ``lash`` sits between the motor and the output. ``play`` in
  [0, lash] is where the output is within it: 0 on the flank that winds the tendon in,
  ``lash`` on the one that pays it out. A taut tendon only pulls, so it holds the spool on the
  winding flank (play 0) whichever way the servo turns (paying out, the rope pulls the spool
  after the retreating motor): the play shows only while a tendon is slack. When the loop then
  has to push from the other flank, the motor first crosses the play, and until it arrives no
  torque reaches the output (target = the spool's position: a slack tendon puts no force on
  it). A slack rope that comes taut again pulls the output back onto the winding flank; the
  model moves it there at once (the motor holds against it within milliseconds, well inside
  one tick). The motor crosses at the speed its P loop gives the error:
  full speed (``max_step`` per tick) at ``saturation`` of error beyond the dead zone (stall
  force over ``kp``, where the loop's output saturates), proportionally less below. A tick in
  which the motor arrives part-way drives the output for the rest of it (its target blended).

With zero lash and dead zone the target is the slewed goal, bit for bit: the ideal servo.
Not modelled: the torque-speed droop and the acceleration limit (register 41).
"""

from __future__ import annotations

from aecom_gym.kernels import kernel
from aecom_gym.kernels.links import push_row
from aecom_gym.tendons import slew


def loop_saturation(model, actuator: int) -> float:
    """m of error beyond the dead zone at which a servo's position loop saturates: its
    actuator's stall force over its ``kp`` (``servo_drive``'s ``saturation``)."""
    return float(model.actuator_forcerange[actuator, 1] / model.actuator_gainprm[actuator, 0])


@kernel
def servo_drive(goal: float, spool: float, taut: bool, play: float, lash: float,
                dead_zone: float, max_step: float, saturation: float) -> tuple[float, float]:
    """One servo's position loop over one tick (module docstring).

    Args:
        goal: m, the slewed goal.
        spool: m, the spool's position (what the encoder reads).
        taut: whether the tendon is stretched (it then holds the spool on the winding flank).
        play: m in [0, lash], where the output sits in the gear play (0: winding flank).
        lash: m of take-up, the gear play.
        dead_zone: m of take-up.
        max_step: m, the motor's travel in one tick at full speed.
        saturation: m, the error beyond the dead zone at which the loop drives full speed.

    Returns:
        (the actuator's target for the tick in m, the new ``play``).
    """
    if taut:
        play = 0.0
    error = goal - spool
    if abs(error) <= dead_zone:
        return spool, play  # not driven: held where it stopped
    sign = 1.0 if error > 0 else -1.0
    target = goal - sign * dead_zone
    if taut:  # the rope keeps the output on the winding flank, following the motor either way
        return target, play
    flank = 0.0 if sign > 0 else lash
    gap = abs(flank - play)
    if gap <= 0.0:
        return target, play  # in contact: the loop drives the output
    drive = (abs(error) - dead_zone) / saturation if saturation > 0 else 1.0
    travel = max_step * min(1.0, drive)
    if travel <= gap:  # the motor is still crossing: no torque on the output
        return spool, play - sign * travel
    return spool + (1.0 - gap / travel) * (target - spool), flank


@kernel
def servo_tick(goal, queue, max_delay, delay, max_step, ctrl, actuators, qpos, spool_qpos,
               ten_length, tendons, rest_length, play, lash, dead_zone, saturation):
    """Slew each world's servo goals toward the command it sent ``delay`` control steps ago,
    run each servo's position loop (``servo_drive``) and hand the targets to the position
    actuators.

    Args:
        goal: (N, 4) m of take-up, the goals the servos hold; updated in place.
        queue: (N, slots, 4) m, the commands on the bus, the newest last.
        max_delay: slots - 1; world n's command is ``queue[n, max_delay - delay[n]]``.
        delay: (N,) int, each world's bus delay in control steps.
        max_step: (N, 4) m, the most a goal moves in one tick (speed limit x tick).
        ctrl: (N, nu) MuJoCo controls; the ``actuators`` (4,) columns get the targets.
        qpos: (N, nq) the physics' positions; ``spool_qpos`` (4,) the spools' columns.
        ten_length: (N, ntendon) tendon lengths (m); ``tendons`` (4,) the ropes' columns,
            ``rest_length`` (4,) m their rest lengths (longer: taut).
        play: (N, 4) m, where each output sits in its gear play; updated in place.
        lash, dead_zone: (N, 4) m of take-up, this episode's gear play and dead zone.
        saturation: m, the loop's error at full speed.
    """
    for n in range(goal.shape[0]):
        slot = max_delay - delay[n]
        for i in range(goal.shape[1]):
            g = slew(goal[n, i], queue[n, slot, i], max_step[n, i])
            goal[n, i] = g
            taut = ten_length[n, tendons[i]] > rest_length[i]
            target, p = servo_drive(g, qpos[n, spool_qpos[i]], taut, play[n, i], lash[n, i],
                                    dead_zone[n, i], max_step[n, i], saturation)
            play[n, i] = p
            ctrl[n, actuators[i]] = target


@kernel
def push_goals(queue, goals):
    """Put this control step's commands ``goals`` (N, 4) m on the bus ``queue`` (N, slots, 4),
    newest last: every slot moves one towards the front and the oldest drops out."""
    for n in range(queue.shape[0]):
        push_row(queue[n], goals[n])
