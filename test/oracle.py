# SPDX-License-Identifier: Apache-2.0
"""Test oracle: the closed loop of the paper as one continuous-time ODE, solved by scipy.

Independent of the package on purpose: it shares nothing with it but parameter values (plain
numbers and names, as in the YAML files). Its LuGre friction (23)-(25), basis terms (18), RBF
network (20), reference profiles, disturbance and law (30) with (33)/(42) are written here again
from the paper, so that a slip in the package's friction, regressor, trajectory or parameter
code does not cancel out. The law is evaluated continuously, the adaptation and the integral of
r are states (and so is z^ of the LuGre observer): no sampling, no hold, no sub-steps. It is
what the sampled core must approach as its rate rises. The LuGre plant only, which is what
section 4 runs; no random signals.

The package's own additions are written here again too: engagement (the law tracks
xd + p0 h(t / D) from the start, p0 = x(0) - xd(0), h the quintic from 1 to 0) and, with an
output limit, conditional integration (theta^ and the integral of r stand still while u is on
the limit and r pushes it further; here that test takes the present u, not the last sample's).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

# The section-4 regressor sets, as the paper lists them (section 4.2), and the complete model.
NAMED_SETS = {"pid": [], "case1": ["coulomb"], "case2": ["coulomb", "viscous"],
              "case3": ["coulomb", "viscous", "drag"],
              "case4": ["coulomb", "viscous", "drag", "lip"],
              "complete": ["stiction", "coulomb", "viscous", "drag", "lip"]}


@dataclass
class OracleRun:
    t: np.ndarray          # (K,) sample times
    e: np.ndarray          # (K,) tracking error
    u: np.ndarray          # (K,) command
    theta: np.ndarray      # (K, n) estimates [m^; P^]


def regressor(c: dict):
    """S(x, x') of the controller values ``c``: a function of scalars returning an array."""
    name = c["regressor"]
    terms = list(c["terms"]) if name == "custom" else NAMED_SETS.get(name, [])
    band = c["zero_velocity_band"]
    basis = {"stiction": lambda x, v: x if abs(v) < band else 0.0,
             "coulomb": lambda x, v: np.sign(v), "viscous": lambda x, v: v,
             "drag": lambda x, v: abs(v) * v, "lip": lambda x, v: np.sqrt(abs(v)) * np.sign(v)}
    centres = np.empty((0, 2))
    if name == "nn":
        if c["nn.centres"]:
            centres = np.reshape(c["nn.centres"], (-1, 2))
        else:   # position-major grid: all velocities of the first position first
            xs = np.linspace(*c["nn.position_range"], c["nn.nodes_position"])
            vs = np.linspace(*c["nn.velocity_range"], c["nn.nodes_velocity"])
            centres = np.array([(x, v) for x in xs for v in vs])
    width_sq = c["nn.width_sq"]
    cx, cv, functions = centres[:, 0].copy(), centres[:, 1].copy(), [basis[t] for t in terms]

    def S(x, v):
        rbf = np.exp(-((x - cx) ** 2 + (v - cv) ** 2) / width_sq)
        return np.concatenate(([f(x, v) for f in functions], rbf)) if functions else rbf
    return S, len(terms) + len(centres)


def reference(tr: dict):
    """(xd, xd', xd'') of the trajectory values ``tr`` at a time t (a float)."""
    if tr["profile"] == "sinusoid":
        a, w = tr["sinusoid.amplitude"], 2 * np.pi * tr["sinusoid.frequency"]
        o, p = tr["sinusoid.offset"], tr["sinusoid.phase"]
        return lambda t: (o + a * np.sin(w * t + p), a * w * np.cos(w * t + p),
                          -a * w * w * np.sin(w * t + p))
    if tr["profile"] == "quintic":
        x0, x1, t0, T = (tr[f"quintic.{k}"] for k in ("start", "end", "t0", "duration"))

        def quintic(t):
            s = min(max((t - t0) / T, 0.0), 1.0)
            return (x0 + (x1 - x0) * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5),
                    (x1 - x0) / T * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4),
                    (x1 - x0) / T ** 2 * (60 * s - 180 * s ** 2 + 120 * s ** 3))
        return quintic
    raise ValueError(f"the oracle has no {tr['profile']} profile")


def engaged(ref, duration: float, speed: float = 0.0):
    """Return ``ref`` as the law tracks it from an axis at rest at 0.

    From xd(0) = 0 (section 4's start) it is unchanged; from anywhere else it is joined over
    ``duration`` seconds, or longer where the join's peak speed, 15/8 |p0| / duration, would
    exceed ``speed`` (> 0).
    """
    p0 = -ref(0.0)[0]
    if duration <= 0 or p0 == 0:
        return ref
    if speed > 0:
        duration = max(duration, 15 / 8 * abs(p0) / speed)

    def joined(t):
        xd, vd, ad = ref(t)
        s = min(t / duration, 1.0)
        return (xd + p0 * (1 - 10 * s ** 3 + 15 * s ** 4 - 6 * s ** 5),
                vd + p0 / duration * (-30 * s ** 2 + 60 * s ** 3 - 30 * s ** 4),
                ad + p0 / duration ** 2 * (-60 * s + 180 * s ** 2 - 120 * s ** 3))
    return joined


def lugre(v, z, coefficients):
    """(z', F) of LuGre (23)-(25) at velocity v and bristle state z."""
    fc, fs, vs, sigma0, sigma1, fv = coefficients
    g = fc + (fs - fc) * np.exp(-(v / vs) ** 2)          # sigma0 g(x') of (25)
    z_dot = v - abs(v) * sigma0 * z / g                   # (23)
    return z_dot, sigma0 * z + sigma1 * z_dot + fv * v    # (24)


def model_friction(c: dict):
    """F^ and z^' of the controller's fixed-model law, as a function of (x, v, vd, r, z^).

    The static feedforward of LuGre's steady-state map g(v) sgn(v) + fv v (the oracle knows no
    other model), and the observer of Canudas de Wit et al. (1995) driven by +k_o r.
    """
    if c["law"] == "adaptive":
        return lambda x, v, vd, r, z_hat: (0.0, 0.0)
    if c["friction.model"] != "lugre":
        raise ValueError("the oracle's model-based laws use a LuGre model only")
    coefficients = tuple(c[f"friction.{k}"] for k in ("fc", "fs", "vs", "sigma0", "sigma1", "fv"))
    if c["law"] == "static_feedforward":
        def static(x, v, vd, r, z_hat):
            speed = vd if c["feedforward_velocity"] == "desired" else v
            fc, fs, vs, _, _, fv = coefficients
            return (fc + (fs - fc) * np.exp(-(speed / vs) ** 2)) * np.sign(speed) + fv * speed, 0.0
        return static

    def observer(x, v, vd, r, z_hat):
        _, _, _, sigma0, sigma1, fv = coefficients
        z_hat_dot = lugre(v, z_hat, coefficients)[0] + c["observer.gain"] * r
        return sigma0 * z_hat + sigma1 * z_hat_dot + fv * v, z_hat_dot
    return observer


def oracle_run(values: dict, duration: float, sample_rate: float, rtol: float = 1e-8,
               atol: float = 1e-10) -> OracleRun:
    """Solve the loop of ``values`` ({node: {parameter: value}}, every parameter given)."""
    p, c = values["plant"], values["controller"]
    if p["friction.model"] != "lugre" or p["disturbance.noise_std"] or p["noise.position_std"] \
            or p["noise.velocity_std"]:
        raise ValueError("the oracle covers the LuGre plant without random signals only")
    m, fc, fs, vs = p["mass"], p["friction.fc"], p["friction.fs"], p["friction.vs"]
    sigma0, sigma1, fv = p["friction.sigma0"], p["friction.sigma1"], p["friction.fv"]
    d0, da, w_d = (p["disturbance.constant"], p["disturbance.amplitude"],
                   2 * np.pi * p["disturbance.frequency"])
    bound = p["disturbance.bound"]
    adaptive = c["law"] == "adaptive"
    S, size = regressor(c) if adaptive else (lambda x, v: np.empty(0), 0)
    n = size + 1
    ref = engaged(reference(values["trajectory"]), c["engage.duration"], c["engage.speed"])
    lam, k1, ki, k2, eps = c["lambda"], c["k1"], c["ki"], c["k2"], c["eps_r"]
    # a model-based law: the mass feedforward fixed at the model's mass, no adaptation
    gamma = np.broadcast_to(np.asarray(c["gamma"] if adaptive else 0.0, dtype=float), (n,))
    theta0 = np.broadcast_to(np.asarray(c["theta0"] if adaptive else c["mass"], dtype=float), (n,))
    model = model_friction(c)
    robust_term = {"none": lambda r: 0.0, "sgn": np.sign, "tanh": lambda r: np.tanh(r / eps),
                   "saturation": lambda r: min(max(r / eps, -1.0), 1.0)}[c["robust"]]
    u_max, sigma, drift = c["u_max"], c["sigma"], p["drift.fc"]

    def disturbance(t):
        d = d0 + da * np.sin(w_d * t)
        return min(max(d, -bound), bound) if bound > 0 else d

    def law(t, y):
        x, v, theta, integral, z_hat = y[0], y[1], y[3:3 + n], y[3 + n], y[4 + n]
        xd, vd, ad = ref(t)
        e, e_dot = xd - x, vd - v
        r = e_dot + lam * e
        phi = np.concatenate(([ad + lam * e_dot], S(x, v)))
        f_hat, z_hat_dot = model(x, v, vd, r, z_hat)
        u = phi @ theta + f_hat + k1 * r + k2 * robust_term(r) + ki * integral
        # on the limit with r pushing further: the adaptation and the integral stand still
        frozen = u_max > 0 and abs(u) > u_max and u * r > 0
        if u_max > 0:
            u = min(max(u, -u_max), u_max)
        return u, r, phi, e, z_hat_dot, frozen

    def rhs(t, y, frozen):
        v, z, theta = y[1], y[2], y[3:3 + n]
        u, r, phi, _, z_hat_dot, _ = law(t, y)
        held = 0.0 if frozen else 1.0
        # fC drifts continuously; the sampled plant holds it over each period, which differs
        # by drift T (6e-5 N at 1 kHz) and shrinks with the rate like any sampling effect
        fc_t = fc + drift * t
        z_dot, f = lugre(v, z, (fc_t, fs, vs, sigma0, sigma1, fv))
        return np.concatenate(([v, (u - f - disturbance(t)) / m, z_dot],
                               held * (gamma * phi * r - sigma * theta),
                               [held * r, z_hat_dot]))

    steps = int(round(duration * sample_rate))
    t_eval = np.arange(steps) / sample_rate
    y0 = np.concatenate(([0.0, 0.0, 0.0], theta0, [0.0, 0.0]))
    if u_max <= 0:
        sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method="LSODA", t_eval=t_eval, rtol=rtol,
                        atol=atol, args=(False,))
        if not sol.success:
            raise RuntimeError(f"oracle failed: {sol.message}")
        times, states = sol.t, sol.y.T
    else:
        # The freeze decided at each sample and held over its period: decided continuously, the
        # loop slides along |u| = u_max, the freeze switching on and off, and the solver crawls.
        # The samples up to the next change of the decision are one piece for the solver:
        # held alike, they need no restart at each sample. A piece is tried over twice the
        # samples of the last one that held, and over one sample after a change.
        states, k, span = [y0], 0, 1
        frozen = law(t_eval[0], y0)[5]
        while k < steps - 1:
            end = min(k + span, steps - 1)
            sol = solve_ivp(rhs, (t_eval[k], t_eval[end]), states[-1], method="LSODA",
                            t_eval=t_eval[k + 1:end + 1], rtol=rtol, atol=atol, args=(frozen,))
            if not sol.success:
                raise RuntimeError(f"oracle failed: {sol.message}")
            for k, y in enumerate(sol.y.T, start=k + 1):
                states.append(y)
                decided = law(t_eval[k], y)[5]
                if decided != frozen:       # the next piece starts here, so decided
                    frozen, span = decided, 1
                    break
            else:
                span *= 2
        times, states = t_eval, np.array(states)
    u, e = np.array([law(t, y)[0:4:3] for t, y in zip(times, states)]).T
    return OracleRun(t=times, e=e, u=u, theta=states[:, 3:3 + n])
