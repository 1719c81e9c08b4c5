"""End-effector paths as files: ``--ee-csv`` (t, x, y, z, qw, qx, qy, qz).

Positions in metres in the robot's base frame, unit quaternions w first, kept
sign-continuous along the path (q and -q are one orientation) and starting with
w >= 0. Numbers as every dmpctl CSV writes them (shortest round-trip ``repr``).
"""

from __future__ import annotations

import numpy as np

from dmpctl.robot.arm import Arm

EE_CSV_HEADER = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")


def ee_path(arm: Arm, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 3) and sign-continuous quaternions (n, 4) of configurations ``x`` (n, d)."""
    from dmpctl.core.quaternion import make_continuous

    pos, quat = arm.poses(x)
    return pos, make_continuous(quat)


def write_ee_csv(path: str, arm: Arm, t: np.ndarray, x: np.ndarray) -> None:
    """The end-effector pose at every sample ``t`` (n,) of configurations ``x`` (n, d)."""
    from dmpctl.io.trajcsv import write_rows
    from dmpctl.io.writers import atomic_output

    pos, quat = ee_path(arm, x)
    with atomic_output(path) as fh:
        fh.write(",".join(EE_CSV_HEADER) + "\n")
        write_rows(fh, np.column_stack([t, pos, quat]))
