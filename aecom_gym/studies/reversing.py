"""Reversing bends on the bench: tendon-PCC and IMU-PCC on the way into a bend and on the way out.

The static study (``aecom_gym.studies.bends``) settles every bend from the straight arm, so the
capstan friction in the disk holes always acts one way. Here the arm follows paths that reverse:

- ``through``: 0 -> +A -> -A -> 0 in one plane, stopping at every ``A / 2``;
- ``around``: back and forth around a bend, 0 -> A -> 1.5 A -> A -> A / 2 -> A.

A signed bend -a in plane beta is a bend a in plane beta + pi. Between stops the commanded bend
ramps at ``RAMP_DEG_S`` (quasi-static: the tendons move at < 3 % of the servo speed), and at
each stop the arm dwells ``DWELL_S`` before it is measured. A stop is on the way **in** when the
bend grew into it (the bending tendon was being wound in, its antagonist paid out) and on the
way **out** when it shrank into it. The commanding is ``bends``': PCC feed-forward plus the
common-mode tension loop, which runs on through the whole path. The sensors are the validation
study's: one sensor episode per path and seed (turn-on errors, the tip MPU9250 through the
Mahony filter for the whole run, encoder quantisation), read on the same physics.

The servos are ideal by default, as in ``bends`` (the spools follow their goals); with
``servo_backlash`` / ``dead_zone_steps`` each control step runs the env's servo loop
(``aecom_gym.envs.servos.servo_drive``) on the spools, at the env's 50 Hz tick.

    python -m aecom_gym.reversing            # the table of docs/experiments/reversing.md
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from aecom_gym import kinematics as kin
from aecom_gym.envs.config import SensorNoise
from aecom_gym.envs.servos import loop_saturation, servo_drive
from aecom_gym.studies.bends import CONTROL_DT, TipErrors, _Bench, bench_model, rms

RAMP_DEG_S = 10.0  # deg/s of commanded bend between stops
DWELL_S = 4.0  # s at each stop before it is measured (the filter's time constant is 1 s)
BEND_DEG = 40.0  # A
BETAS_DEG = (0.0, 45.0)  # a tendon plane, and between two


def paths(bend_deg: float = BEND_DEG) -> dict[str, np.ndarray]:
    """The signed stops (deg) of each path."""
    a = bend_deg
    return {"through": np.array([0, a / 2, a, a / 2, 0, -a / 2, -a, -a / 2, 0]),
            "around": np.array([0, a, 1.5 * a, a, a / 2, a])}


@dataclass
class PathRun(TipErrors):
    """The stops of one path in one plane, read by one sensor episode (arm base frame, m)."""

    path: str
    beta: float  # rad
    alpha: np.ndarray  # (n,) rad, signed commanded bend at each stop
    way_in: np.ndarray  # (n,) bool: the bend grew into the stop (the start counts as in)
    true_tip: np.ndarray  # (n, 3)
    tendon_pcc_tip: np.ndarray  # (n, 3)
    imu_pcc_tip: np.ndarray  # (n, 3)
    min_tension: np.ndarray  # (n,) N

    def in_out_pairs(self) -> list[tuple[int, int]]:
        """(way-in stop, way-out stop) of the same signed bend: each way-out stop paired with
        the first way-in stop of its bend."""
        pairs = []
        for j in np.nonzero(~self.way_in)[0]:
            same = np.nonzero(self.way_in & np.isclose(self.alpha, self.alpha[j]))[0]
            if len(same):
                pairs.append((int(same[0]), int(j)))
        return pairs


class _PathBench(_Bench):
    """``bends``' bench, driven along a path instead of settled from straight each time."""

    def __init__(self, model, noises, min_tension, lash=0.0, dead_zone=0.0):
        super().__init__(model, noises, min_tension)
        p = self.robot.params
        servo = self.robot.ids.servo_actuators[0]
        self.lash, self.dead_zone = lash * p.spool_radius, dead_zone
        self.saturation = loop_saturation(model, servo)
        self.max_step = p.servo_max_speed * p.spool_radius * CONTROL_DT

    def follow(self, path: str, stops_deg: np.ndarray, beta: float, seeds: Sequence[int],
               key: int) -> list[PathRun]:
        """Run one path in plane ``beta`` (rad) from the straight arm; sensor episode ``i`` is
        seeded with ``(seeds[i], key)``."""
        d, rb = self.data, self.robot
        readings = self.power_up(seeds, key)
        self.play = np.zeros(4)
        rows, now = [], float(stops_deg[0])
        for k, stop in enumerate(stops_deg):
            ramp = max(1, int(round(abs(stop - now) / RAMP_DEG_S / CONTROL_DT)))
            command = np.concatenate([np.linspace(now, stop, ramp + 1)[1:] if k else [],
                                      np.full(int(round(DWELL_S / CONTROL_DT)), stop)])
            for a in command:
                readings = self._control_step(np.deg2rad(a), beta)
            true, _, base, R_tip = self._truth()
            est = [np.concatenate(self._estimate(r, base, R_tip)) for r in readings]
            rows.append((np.deg2rad(stop), k == 0 or abs(stop) > abs(now), true, est,
                         rb.tensions(d).min()))
            now = float(stop)
        alpha, way_in = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        true = np.array([r[2] for r in rows])
        est = np.array([r[3] for r in rows])  # (n, episodes, 7)
        tmin = np.array([r[4] for r in rows])
        return [PathRun(path, beta, alpha, way_in, true, est[:, i, 0:3], est[:, i, 3:6], tmin)
                for i in range(len(seeds))]

    def _control_step(self, alpha: float, beta: float) -> list:
        """One control step at the signed bend ``alpha`` (rad) in plane ``beta``: the
        readings after it."""
        d, rb = self.data, self.robot
        p, ids = rb.params, rb.ids
        bend, plane = (alpha, beta) if alpha >= 0 else (-alpha, beta + np.pi)
        tension = rb.tensions(d)
        goal = self.tension_goal(-kin.tendon_displacements(bend, plane, p.routing_radius),
                                 tension)
        if self.lash > 0 or self.dead_zone > 0:
            spool = d.qpos[ids.spool_qpos]
            for i in range(4):
                goal[i], self.play[i] = servo_drive(
                    goal[i], spool[i], tension[i] > 0, self.play[i], self.lash,
                    self.dead_zone, self.max_step, self.saturation)
        return self.drive(goal)


def run(hole_friction: float | None = None, episodes: int = 4, seed: int = 0,
        bend_deg: float = BEND_DEG, betas_deg: Sequence[float] = BETAS_DEG,
        min_tension: float = 1.0, servo_backlash: float = 0.0, dead_zone_steps: int = 0,
        noise: SensorNoise | None = None, tip_mass: float = 0.0) -> list[PathRun]:
    """Every path in every plane, each read by ``episodes`` sensor episodes (seeds ``seed``,
    ``seed + 1``, ...).

    Args:
        hole_friction: the capstan coefficient (None: the model's 0.15; 0: no friction).
        bend_deg: A, deg.
        servo_backlash: rad at the servo output (0: ideal servos, as ``bends``).
        dead_zone_steps: the servos' dead zone in encoder steps.
        noise: the sensors' magnitudes (None: ``SensorNoise()``).
    """
    if not 0 < bend_deg <= 60:
        raise ValueError(f"bend_deg must be in (0, 60] deg, got {bend_deg!r}")
    model = bench_model(tip_mass, hole_friction=hole_friction)
    p_steps = float(model.numeric("servo_steps_per_rev").data[0])
    zone = dead_zone_steps * 2 * np.pi * float(model.numeric("spool_radius").data[0]) / p_steps
    noise = SensorNoise() if noise is None else noise
    bench = _PathBench(model, [noise] * episodes, min_tension, servo_backlash, zone)
    seeds = [seed + i for i in range(episodes)]
    out = []
    for name, stops in paths(bend_deg).items():
        for beta in betas_deg:
            out += bench.follow(name, stops, np.deg2rad(beta), seeds, key=len(out))
    return out


#: the table's configurations, label -> ``run`` keyword arguments: the model's hole friction
#: (0.15) with ideal servos, none, and the friction with the servos at the centre of the
#: randomisation's gear play (1 deg) and their default dead zone (1 step), then at twice the
#: top of its range (3 deg, 3 steps): gear play as a factor
CONFIGURATIONS = {
    "friction": {},
    "no friction": {"hole_friction": 0.0},
    "friction + servo play": {"servo_backlash": np.deg2rad(1.0), "dead_zone_steps": 1},
    "friction + 3x servo play": {"servo_backlash": np.deg2rad(3.0), "dead_zone_steps": 3},
}


@dataclass
class Summary:
    """In/out statistics of a set of runs (mm)."""

    tendon_in: float  # RMS over the way-in stops
    tendon_out: float  # RMS over the way-out stops
    tendon_gap: float  # mean |out - in| over stops of the same bend
    imu_in: float
    imu_out: float
    imu_gap: float


def summarise(runs: Sequence[PathRun]) -> Summary:
    cells = []
    for err in (lambda r: r.tendon_error, lambda r: r.imu_error):
        e_in = np.concatenate([err(r)[r.way_in] for r in runs])
        e_out = np.concatenate([err(r)[~r.way_in] for r in runs])
        gap = np.concatenate([[abs(err(r)[j] - err(r)[i]) for i, j in r.in_out_pairs()]
                              for r in runs])
        cells += [1e3 * rms(e_in), 1e3 * rms(e_out), 1e3 * float(np.mean(gap))]
    return Summary(*cells)


def table(results: dict[str, Sequence[PathRun]]) -> str:
    """Markdown: per configuration and path, the in/out RMS errors and the mean in/out
    difference over stops of the same bend (mm)."""
    rows = ["| configuration | path | tendon-PCC in RMS | tendon-PCC out RMS "
            "| tendon-PCC mean abs(out - in) | IMU-PCC in RMS | IMU-PCC out RMS "
            "| IMU-PCC mean abs(out - in) |", "|---|---|---|---|---|---|---|---|"]
    for label, runs in results.items():
        for path in dict.fromkeys(r.path for r in runs):
            s = summarise([r for r in runs if r.path == path])
            rows.append(f"| {label} | {path} | " + " | ".join(f"{x:.2f}" for x in (
                s.tendon_in, s.tendon_out, s.tendon_gap, s.imu_in, s.imu_out, s.imu_gap))
                + " |")
    return "\n".join(rows)


def stops_table(results: dict[str, Sequence[PathRun]], path: str = "through",
                beta: float = 0.0) -> str:
    """Markdown: one path's stops in one plane, each configuration's errors (mm, the mean over
    the sensor episodes)."""
    labels = list(results)
    head = "| stop (deg) | way | " + " | ".join(
        f"{lab}: tendon-PCC | {lab}: IMU-PCC" for lab in labels) + " |"
    rows = [head, "|---|---|" + "---|" * (2 * len(labels))]
    picked = {lab: [r for r in runs if r.path == path and np.isclose(r.beta, beta)]
              for lab, runs in results.items()}
    first = picked[labels[0]][0]
    for k, a in enumerate(first.alpha):
        cells = []
        for lab in labels:
            runs = picked[lab]
            cells += [f"{1e3 * np.mean([r.tendon_error[k] for r in runs]):.2f}",
                      f"{1e3 * np.mean([r.imu_error[k] for r in runs]):.2f}"]
        way = "in" if first.way_in[k] else "out"
        rows.append(f"| {np.rad2deg(a):+.0f} | {way} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bend", type=float, default=BEND_DEG, help="A, deg")
    parser.add_argument("--episodes", type=int, default=4,
                        help="sensor episodes per path (seeds SEED, SEED+1, ...)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tip-mass", type=float, default=0.0, help="kg")
    args = parser.parse_args(argv)
    results = {label: run(episodes=args.episodes, seed=args.seed, bend_deg=args.bend,
                          tip_mass=args.tip_mass, **kwargs)
               for label, kwargs in CONFIGURATIONS.items()}
    print(table(results))
    for path in paths(args.bend):
        print(f"\n{path}, beta = 0 (mean over the sensor episodes, mm)\n")
        print(stops_table(results, path))


if __name__ == "__main__":
    main()
