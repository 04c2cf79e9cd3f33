"""Test oracle: the closed loop of the paper as one continuous-time ODE, solved by scipy.

Plant (1) with LuGre (23)-(25), the law (30) evaluated continuously, adaptation (33)/(42) and the
integral of r as states. No sampling, no hold, no sub-steps: what the sampled core must approach
as its rate rises. Only for the LuGre plant without disturbance, which is what section 4 runs.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from friction_servo_ros.core.controller import ControllerConfig
from friction_servo_ros.core.plant import PlantConfig


def oracle_run(plant: PlantConfig, control: ControllerConfig, regressor, reference, duration: float,
               sample_rate: float, method: str = "LSODA", rtol: float = 1e-8, atol: float = 1e-10):
    """Solve the loop; return (t, e, u, r) sampled at ``sample_rate`` like the core's Run."""
    if plant.friction_model != "lugre" or not plant.disturbance.is_zero:
        raise ValueError("the oracle covers the undisturbed LuGre plant only")
    c, m = plant.friction, plant.mass
    lam, ki = control.lambda_, control.ki
    n = regressor.size + 1
    k1, gamma, theta0 = (a[0] for a in control.batch_arrays(n, 1))

    def law(t, y):
        x, v, theta, integral = y[0], y[1], y[3:3 + n], y[3 + n]
        xd, vd, ad = reference(t)
        e, e_dot = xd - x, vd - v
        r = e_dot + lam * e
        phi = np.concatenate(([ad + lam * e_dot], regressor(x, v)))
        robust = {"none": 0.0, "sgn": np.sign(r), "tanh": np.tanh(r / control.eps_r),
                  "saturation": np.clip(r / control.eps_r, -1, 1)}[control.robust]
        u = phi @ theta + k1 * r + control.k2 * robust + ki * integral
        if control.u_max > 0:
            u = np.clip(u, -control.u_max, control.u_max)
        return u, r, phi

    def rhs(t, y):
        v, z, theta = y[1], y[2], y[3:3 + n]
        u, r, phi = law(t, y)
        g = c.fc + (c.fs - c.fc) * np.exp(-(v / c.vs) ** 2)
        z_dot = v - abs(v) * c.sigma0 * z / g
        f = c.sigma0 * z + c.sigma1 * z_dot + c.fv * v
        return np.concatenate(([v, (u - f) / m, z_dot], gamma * phi * r - control.sigma * theta, [r]))

    steps = int(round(duration * sample_rate))
    t_eval = np.arange(steps) / sample_rate
    y0 = np.concatenate(([0.0, 0.0, 0.0], theta0, [0.0]))
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"oracle failed: {sol.message}")
    u, r = np.array([law(t, y)[:2] for t, y in zip(sol.t, sol.y.T)]).T
    return sol.t, reference(sol.t)[0] - sol.y[0], u, r
