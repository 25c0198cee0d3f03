"""An independent, slow, per-pose reference for the forward kinematics of rigid platforms.

Written apart from ``cdpr.platform.forward``: one set of lengths at a time, the 6 + 2m equations
of docs/physics.md ("Rigid platforms") in the unknowns (x, y, z, roll, pitch, yaw, H_i, V_i),
orientation from ``scipy.spatial.transform.Rotation``, solved by ``scipy.optimize.fsolve``
(MINPACK hybrd with its finite-difference Jacobian). The start, unless given: the straight-cable
least-squares pose (``scipy.optimize.least_squares`` on the chords), the least-norm straight
tensions there (``numpy.linalg.lstsq``) giving each H_i, and V_i from the straight cable's
vertical pull plus its own weight. Only the robot's data is used.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import fsolve, least_squares
from scipy.spatial.transform import Rotation

from cdpr.robot import Robot


def _points(robot: Robot, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Attachment points B (m, 3), arms R b (m, 3) and the arm of the centre of mass (3,)."""
    assert robot.platform is not None
    rotation = Rotation.from_euler("xyz", pose[3:6]).as_matrix()
    arms = robot.platform.attachments @ rotation.T
    return pose[:3] + arms, arms, rotation @ robot.platform.center_of_mass


def _load(robot: Robot) -> np.ndarray:
    return np.array([0.0, 0.0, -robot.end_effector_mass * robot.gravity]) + robot.external_force


class Equations:
    """The 6 + 2m residuals of one set of lengths L0 (m,), scaled to order one."""

    def __init__(self, robot: Robot, L0: np.ndarray) -> None:
        self.robot = robot
        self.L0 = np.asarray(L0, dtype=float)
        self.m = robot.n_cables
        self.w = np.array([c.linear_density * robot.gravity for c in robot.cables])
        self.inv_ea = np.array(
            [0.0 if c.axial_stiffness is None else 1.0 / c.axial_stiffness for c in robot.cables]
        )
        self.force = 1.0 + float(np.linalg.norm(_load(robot)))
        self.length = float(np.max(self.L0))

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m = self.m
        return x[:6], x[6 : 6 + m] * self.force, x[6 + m :] * self.force

    def pack(self, pose: np.ndarray, H: np.ndarray, V: np.ndarray) -> np.ndarray:
        return np.concatenate([pose, H / self.force, V / self.force])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        pose, H, V = self.unpack(x)
        H = np.abs(H)  # fsolve may wander through H < 0; the catenary needs H > 0
        B, arms, mass_arm = _points(self.robot, pose)
        span = self.robot.anchors - B
        d = np.hypot(span[:, 0], span[:, 1])
        h = span[:, 2]
        L0, w, inv_ea = self.L0, self.w, self.inv_ea
        Vb = V - w * L0
        reach_d = H * L0 * inv_ea + H / w * (np.arcsinh(V / H) - np.arcsinh(Vb / H))
        reach_h = (V * L0 - 0.5 * w * L0 * L0) * inv_ea + (np.hypot(H, V) - np.hypot(H, Vb)) / w
        forces = np.column_stack([H * span[:, 0] / d, H * span[:, 1] / d, Vb])
        load = _load(self.robot)
        total = forces.sum(axis=0) + load
        moment = np.cross(arms, forces).sum(axis=0) + np.cross(mass_arm, load)
        return np.concatenate(
            [
                (reach_d - d) / self.length,
                (reach_h - h) / self.length,
                total / self.force,
                moment / (self.force * self.length),
            ]
        )


def straight_start(robot: Robot, L0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The straight-cable least-squares pose (6,) and (H, V) of the least-norm tensions there."""
    centre = robot.anchors.mean(axis=0)
    guess = np.array([centre[0], centre[1], centre[2] - float(np.mean(L0)), 0.0, 0.0, 0.0])

    def misfit(pose: np.ndarray) -> np.ndarray:
        B, _, _ = _points(robot, pose)
        return np.linalg.norm(robot.anchors - B, axis=1) - L0

    pose = least_squares(misfit, guess, xtol=1e-14, ftol=1e-14, gtol=1e-14).x
    B, arms, mass_arm = _points(robot, pose)
    span = robot.anchors - B
    unit = span / np.linalg.norm(span, axis=1)[:, None]
    matrix = np.vstack([unit.T, np.cross(arms, unit).T])
    load = _load(robot)
    tension = np.linalg.lstsq(
        matrix, -np.concatenate([load, np.cross(mass_arm, load)]), rcond=None
    )[0]
    w = np.array([c.linear_density * robot.gravity for c in robot.cables])
    tension = np.maximum(tension, 0.1 * float(np.linalg.norm(load)) / robot.n_cables)
    d = np.hypot(span[:, 0], span[:, 1])
    return pose, tension * d / np.linalg.norm(span, axis=1), tension * unit[:, 2] + w * L0


def forward(
    robot: Robot,
    L0: np.ndarray,
    start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, bool]:
    """The pose (6,) where the platform settles for lengths L0 (m,), and whether fsolve says it
    converged with every residual below 1e-10 (in the scaled units above)."""
    equations = Equations(robot, L0)
    pose, H, V = straight_start(robot, L0) if start is None else start
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        x, _, flag, _ = fsolve(
            equations, equations.pack(pose, H, V), full_output=True, xtol=1e-14, maxfev=20_000
        )
        converged = flag == 1 and bool(np.max(np.abs(equations(x))) < 1e-10)
    return x[:6], converged
