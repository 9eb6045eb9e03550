"""Static kinematics accuracy: tendon-PCC vs IMU-PCC against the simulator's ground truth.

The paper's claim (Sec. III-A, V-C): under tip loads the arm bends away from what the spool
positions say (tendons stretch and rub in the disk holes, curvature stops being constant),
while the tip IMU still sees the real tip attitude. This CLI measures it on a grid of static
bends with the UAV on the bench mount (``aecom_gym.studies.bends``: how a bend is commanded,
settled, read and estimated):

    python -m aecom_gym.studies.validation               # loads 0, 10, 20, 50 g; a table (mm)
    python -m aecom_gym.studies.validation --sensitivity --plot docs/images/sensitivity.png

``--sensitivity`` runs the study of how the IMU-PCC vs tendon-PCC gap depends on tendon
stiffness, friction, IMU attitude error and gyro bias (``aecom_gym.studies.sensitivity``)
instead.
"""

from __future__ import annotations

import argparse

import numpy as np

from aecom_gym.studies import sensitivity
from aecom_gym.studies.bends import BendErrors, load_errors, rms

LOADS_G = (0, 10, 20, 50)  # g, the table's tip loads


def error_table(loads_g=LOADS_G, episodes: int = 4, seed: int = 0, **grid) -> str:
    """Markdown table: RMS and max tip-position error (mm) per tip load and estimator over the
    grid's bends x ``episodes`` sensor episodes, and the filter's RMS tilt error (deg)."""
    rows = ["| tip load (g) | tendon-PCC RMS (mm) | tendon-PCC max (mm) | IMU-PCC RMS (mm) "
            "| IMU-PCC max (mm) | oracle RMS (mm) | oracle max (mm) | IMU tilt RMS (deg) |",
            "|---|---|---|---|---|---|---|---|"]
    for load in loads_g:
        cells = error_cells(load_errors(load / 1000.0, episodes, seed, **grid))
        rows.append(f"| {load:g} | " + " | ".join(f"{x:.2f}" for x in cells) + " |")
    return "\n".join(rows)


def error_cells(e: BendErrors) -> np.ndarray:
    """One row of ``error_table``: the tendon-PCC, IMU-PCC and oracle tip errors' RMS and max
    (mm), then the filter's RMS tilt error (deg)."""
    mm = [1e3 * f(x) for x in (e.tendon_error, e.imu_error, e.oracle_error)
          for f in (rms, np.max)]
    return np.array([*mm, np.rad2deg(rms(e.imu_tilt_error))])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loads", type=float, nargs="+", default=None,
                        help="tip loads in grams (default 0 10 20 50; 0 20 50 with "
                             "--sensitivity)")
    parser.add_argument("--min-tension", type=float, default=1.0, help="N")
    parser.add_argument("--seed", type=int, default=0, help="the sensors' first seed")
    parser.add_argument("--episodes", type=int, default=4,
                        help="sensor episodes per bend (seeds SEED, SEED+1, ...)")
    parser.add_argument("--sensitivity", action="store_true",
                        help="the IMU-PCC vs tendon-PCC gap against tendon stiffness, "
                             "friction, IMU attitude error and gyro bias "
                             "(aecom_gym.studies.sensitivity)")
    parser.add_argument("--plot", default=None, help="with --sensitivity: write the plot here")
    args = parser.parse_args(argv)
    if args.sensitivity:
        study = sensitivity.run(tuple(args.loads or (0, 20, 50)), episodes=args.episodes,
                                seed=args.seed, min_tension=args.min_tension)
        print(sensitivity.table(study))
        if args.plot:
            sensitivity.plot(study, args.plot)
        return
    print(error_table(tuple(args.loads or LOADS_G), args.episodes, args.seed,
                      min_tension=args.min_tension))


if __name__ == "__main__":
    main()
