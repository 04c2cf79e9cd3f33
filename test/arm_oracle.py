# SPDX-License-Identifier: Apache-2.0
"""Test oracle: the planar two-link arm of config/two_link.urdf in closed form, solved by scipy.

Independent of the package and of Pinocchio on purpose: the textbook equations of a two-bar arm
in a vertical plane (Spong, Hutchinson & Vidyasagar, Robot Modeling and Control, 7.4.2), its
numbers written here again from the URDF's comment, and LuGre (23)-(25) at each joint written
again too, so that a slip in the URDF, the rigid body or the integrator does not cancel out.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

L1, LC1, LC2 = 0.5, 0.25, 0.2      # m: first bar's length, the centres of mass
M1, M2 = 2.0, 1.2                  # kg
I1, I2 = M1 * 0.5 ** 2 / 12, M2 * 0.4 ** 2 / 12   # kg m^2 about each centre, in the plane


def mass_matrix(q):
    c2 = np.cos(q[1])
    m11 = M1 * LC1 ** 2 + I1 + M2 * (L1 ** 2 + LC2 ** 2 + 2 * L1 * LC2 * c2) + I2
    m12 = M2 * (LC2 ** 2 + L1 * LC2 * c2) + I2
    return np.array([[m11, m12], [m12, M2 * LC2 ** 2 + I2]])


def bias(q, v, gravity):
    """C(q, q') q' + g(q), the angles from the horizontal, positive upwards."""
    h = -M2 * L1 * LC2 * np.sin(q[1])
    coriolis = np.array([h * (2 * v[0] * v[1] + v[1] ** 2), -h * v[0] ** 2])
    g1 = (M1 * LC1 + M2 * L1) * gravity * np.cos(q[0]) + M2 * LC2 * gravity * np.cos(q[0] + q[1])
    return coriolis + np.array([g1, M2 * LC2 * gravity * np.cos(q[0] + q[1])])


def energy(q, v, gravity):
    height = (M1 * LC1 + M2 * L1) * np.sin(q[0]) + M2 * LC2 * np.sin(q[0] + q[1])
    return 0.5 * v @ mass_matrix(q) @ v + gravity * height


def lugre(v, z, c):
    """(z', f) of (23)-(25) at one joint, ``c`` a dict of its coefficients."""
    g = c["fc"] + (c["fs"] - c["fc"]) * np.exp(-(v / c["vs"]) ** 2)
    z_dot = v - abs(v) * c["sigma0"] * z / g
    return z_dot, c["sigma0"] * z + c["sigma1"] * z_dot + c["fv"] * v


def solve(torque, hold, intervals, friction, gravity, q0=(0.0, 0.0), samples=1, rtol=1e-11,
          atol=1e-13):
    """Solve the arm under ``torque(k)`` held over [k hold, (k + 1) hold).

    Returns the states (q, q', z) at ``samples`` even instants of each interval, its end the
    last: (intervals * samples, 6). One LSODA solve per interval, since the input jumps between
    them.
    """
    def rhs(t, y, tau):
        q, v, z = y[0:2], y[2:4], y[4:6]
        rates = [lugre(v[j], z[j], friction[j]) for j in range(2)]
        f = np.array([r[1] for r in rates])
        a = np.linalg.solve(mass_matrix(q), tau - bias(q, v, gravity) - f)
        return np.concatenate([v, a, [r[0] for r in rates]])
    y = np.array([*q0, 0.0, 0.0, 0.0, 0.0])
    states = []
    for k in range(intervals):
        t_eval = np.linspace(k * hold, (k + 1) * hold, samples + 1)[1:]
        sol = solve_ivp(rhs, (k * hold, (k + 1) * hold), y, method="LSODA", rtol=rtol,
                        atol=atol, t_eval=t_eval, args=(np.asarray(torque(k), dtype=float),))
        states.append(sol.y.T)
        y = sol.y[:, -1]
    return np.concatenate(states)
