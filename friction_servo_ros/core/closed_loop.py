# SPDX-License-Identifier: Apache-2.0
"""The offline closed loop: plant, reference and sampled controller in one process.

Per sample k: measure x(t_k), evaluate the law at t_k, hold u_k over [t_k, t_k + T] while the
plant takes its sub-steps; with the plant's ``command_delay``, u_k acts from t_k + delay on
instead (command_hold.py). The lockstep ROS loop runs the very same kernels in the same order.
Every array of a ``Run`` has time first and the batch second, so a sweep of B gain sets, B
plants (a Monte Carlo study) and a single configuration (B = 1) are one code path.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .command_hold import CommandDelay
from .controller import FAULT_OUT, OUTPUTS, ControllerConfig, LawAxis, LawModel, U, law_step
from .jit import kernel, prange
from .plant import PlantConfig, ServoPlant, advance_axis, drifted
from .regressors import Regressor

DEFAULT_RATE = 1000.0       # Hz: control rate, one plant command per period


@dataclass
class Run:
    t: np.ndarray             # (K,) sample times
    xd: np.ndarray            # (K,) reference position, velocity, acceleration
    vd: np.ndarray
    ad: np.ndarray
    x: np.ndarray             # (K, B) measured position and velocity
    v: np.ndarray
    friction: np.ndarray      # (K, B) true friction force of the plant at t_k
    outputs: np.ndarray       # (K, B, len(OUTPUTS)) every term of the law, see controller.OUTPUTS
    theta: np.ndarray         # (K, B, n) estimates [m^; P^] after the update of sample k, or
                              # (1, B, n), the final one only (simulate's keep_theta=False)
    diverged: np.ndarray      # (B,) bool
    labels: tuple[str, ...]   # names of theta's entries

    def __getattr__(self, name):
        """``run.e``, ``run.u``, ``run.u_friction``... : one column of ``outputs``, (K, B)."""
        if name in OUTPUTS:
            return self.outputs[:, :, OUTPUTS.index(name)]
        raise AttributeError(name)


class PlantBatch(NamedTuple):
    """The plants of a batch as the loop takes them, one entry each (``_plant_batch``)."""

    code: int                   # friction model code, shared
    mass: np.ndarray            # (B,)
    coefficients: np.ndarray    # (B, 14) FrictionCoefficients.as_array()
    band: float                 # zero-velocity band, shared
    fc_drift: np.ndarray        # (B,) N/s
    x0: np.ndarray              # (B,) initial position and velocity, the bristles at rest
    v0: np.ndarray
    disturbance: np.ndarray     # (K, B, substeps) d at the end of each sub-step
    noise: np.ndarray           # (K, B, 2) measurement noise on x and x'
    delay_periods: int          # the command delay, shared: CommandDelay's periods and switch
    switch: float


class RunArrays(NamedTuple):
    """What the loop writes, each entry's block contiguous (a Run shows them time first)."""

    x: np.ndarray               # (B, K) measured position
    v: np.ndarray               # (B, K) measured velocity
    friction: np.ndarray        # (B, K) true friction at t_k
    outputs: np.ndarray         # (B, K, len(OUTPUTS))
    theta: np.ndarray           # (B, K or 1, n)
    diverged: np.ndarray        # (B,) bool


@kernel(parallel=True)
def _loop(t, reference, period, plant, axes, basis, compensation, out):
    # The law's model comes in its two parts and is put together per entry: numba's parallel
    # loops take flat tuples, not tuples of tuples (numba issue 9098). The tuples' arrays are
    # taken apart before the loop: written as fields inside it, some writes were lost here.
    xd, vd, ad = reference
    x_out, v_out, friction_out, law_out, theta_out, diverged = out
    gains, gamma, theta, memory, phi = axes
    noise, disturbance, coefficients, fc_drift, mass, x0, v0 = (
        plant.noise, plant.disturbance, plant.coefficients, plant.fc_drift, plant.mass, plant.x0,
        plant.v0)
    delay, switch = plant.delay_periods, plant.switch
    batch, steps = x_out.shape
    h = period / disturbance.shape[2]
    last_theta = theta_out.shape[1] - 1
    for b in prange(batch):   # the entries of a batch are independent loops
        x, v, z, friction = x0[b], v0[b], 0.0, 0.0
        axis = LawAxis(gains[b], gamma[b], theta[b], memory[b], phi[b])
        model = LawModel(basis, compensation)
        for k in range(steps):
            xm = x + noise[k, b, 0]
            vm = v + noise[k, b, 1]
            x_out[b, k], v_out[b, k], friction_out[b, k] = xm, vm, friction
            law_step(xm, vm, (xd[k], vd[k], ad[k]), period, axis, model, law_out[b, k])
            theta_out[b, min(k, last_theta)] = axis.theta
            # A law that faulted (a diverged loop) commands 0 from then on (controller.py), and
            # the axis goes on under what it was sent: every number stays finite.
            if law_out[b, k, FAULT_OUT] != 0.0:
                diverged[b] = True
            j = k - delay          # the sample whose command takes over in this period
            u = law_out[b, j, U] if j >= 0 else 0.0
            earlier = law_out[b, j - 1, U] if j >= 1 else 0.0
            c = drifted(coefficients[b], fc_drift[b], t[k])
            x, v, z, friction = advance_axis(plant.code, x, v, z, u, disturbance[k, b], h,
                                             mass[b], c, plant.band, earlier, switch)


def sample_times(duration: float, rate: float):
    """Sample times and period, from an integer period in nanoseconds as ROS stamps carry it.

    The lockstep nodes compute t_k = k * period_ns / 1e9 from their stamps; the same formula
    here makes the offline loop see bit-identical times. They run until t_k reaches the
    duration in whole nanoseconds, so a duration between two periods takes the later one.
    """
    period_ns = round(1e9 / rate)
    steps = -(-round(duration * 1e9) // period_ns)
    return np.arange(steps, dtype=np.int64) * period_ns / 1e9, period_ns / 1e9


def _plant_batch(plants: Sequence[PlantConfig], batch: int, t, period: float,
                 initial=(0.0, 0.0)) -> PlantBatch:
    """Take what the loop needs of the plants, per batch entry.

    One plant for the whole batch (a gain sweep) is broadcast, its noise drawn for all B entries
    at once as before. Several plants each draw their own signals as if each ran alone, so an
    entry's run is bit-identical to that plant's run by itself.
    """
    first = plants[0]
    for plant in plants[1:]:
        for name in ("friction_model", "zero_velocity_band", "max_substep", "command_delay"):
            if getattr(plant, name) != getattr(first, name):
                raise ValueError(f"the plants of one batch must share {name}: "
                                 f"{getattr(first, name)!r} and {getattr(plant, name)!r}")
    axes = [ServoPlant(plant) for plant in plants]
    code, _, _, band = axes[0].kernel_parameters
    steps = t.size
    if len(plants) == 1:
        disturbance = axes[0].disturbance_samples(t, period)[:, None, :]
        noise = first.noise.source()((steps, batch))
    else:
        disturbance = np.stack([axis.disturbance_samples(t, period) for axis in axes], axis=1)
        noise = np.stack([plant.noise.source()((steps, 1))[:, 0] for plant in plants], axis=1)
    def per_entry(values):
        return np.ascontiguousarray(np.broadcast_to(np.array(values, dtype=float),
                                                    (batch,) + np.shape(values[0])))
    try:
        x0, v0 = (np.array(np.broadcast_to(np.asarray(a, dtype=float), (batch,)))
                  for a in initial)
    except ValueError as error:
        raise ValueError(f"initial (x(0), x'(0)) must be numbers or {batch} of each: "
                         f"{error}") from None
    if not (np.all(np.isfinite(x0)) and np.all(np.isfinite(v0))):
        raise ValueError("initial (x(0), x'(0)) must be finite")
    delay = CommandDelay.of(first.command_delay, round(period * 1e9), first.substeps(period))
    return PlantBatch(
        code, per_entry([axis.kernel_parameters[1] for axis in axes]),
        per_entry([axis.kernel_parameters[2] for axis in axes]), float(band),
        per_entry([plant.fc_drift for plant in plants]), x0, v0,
        np.ascontiguousarray(np.broadcast_to(disturbance, (steps, batch, disturbance.shape[2]))),
        noise, delay.periods, delay.switch)


def simulate(
    plant_config: PlantConfig | Sequence[PlantConfig],
    controller_config: ControllerConfig,
    regressor: Regressor,
    reference,
    duration: float,
    rate: float = DEFAULT_RATE,
    batch: int = 1,
    keep_theta: bool = True,
    initial=(0.0, 0.0),
) -> Run:
    """Run the sampled loop for ``duration`` s, for B gain sets or B plants at once.

    Parameters
    ----------
    plant_config
        One plant for every entry, or a sequence of B plants (one friction model, zero-velocity
        band and sub-step for all).
    controller_config
        The law's gains; ``k1`` and ``gamma`` may vary over the batch.
    regressor
        The regressor S of (30).
    reference
        A profile ``reference(t) -> (xd, xd', xd'')`` (core/trajectory.py).
    duration, rate
        Seconds of sim time, and samples per second.
    batch
        B, the number of entries (the plants' count where several are given).
    keep_theta
        False keeps only the final estimate: what a study of metrics needs, and 1/40 of the
        memory of a run with the RBF network's 101 estimates.
    initial
        (x(0), x'(0)), each one number or one per entry; section 4 starts at rest at 0. The
        bristles start relaxed (z = 0).

    Returns
    -------
    Run
        Every sample's state, friction and term of the law, time first and the batch second.

    References
    ----------
    S. S. Ge, T. H. Lee, S. X. Ren, Adaptive friction compensation of servo mechanisms,
    Int. J. Systems Science 32(4), 2001, section 4.
    """
    if not rate > 0 or not duration > 0:
        raise ValueError(f"rate and duration must be > 0, got rate={rate}, duration={duration}")
    plants = [plant_config] if isinstance(plant_config, PlantConfig) else list(plant_config)
    if not plants or (len(plants) > 1 and batch not in (1, len(plants))):
        raise ValueError(
            f"give one plant or one per batch entry: {len(plants)} plants, batch {batch}"
        )
    batch = max(batch, len(plants))
    t, period = sample_times(duration, rate)
    steps = t.size
    xd, vd, ad = (
        np.ascontiguousarray(np.broadcast_to(a, t.shape), dtype=float) for a in reference(t)
    )
    plant = _plant_batch(plants, batch, t, period, initial)
    axes = controller_config.law_axes(regressor, batch)
    x, v, friction = (np.empty((batch, steps)) for _ in range(3))
    out = RunArrays(x, v, friction, outputs=np.empty((batch, steps, len(OUTPUTS))),
                  theta=np.empty((batch, steps if keep_theta else 1, regressor.size + 1)),
                  diverged=np.zeros(batch, dtype=np.bool_))
    _loop(t, (xd, vd, ad), period, plant, axes, *controller_config.law_model(regressor), out)
    return Run(t=t, xd=xd, vd=vd, ad=ad, x=out.x.T, v=out.v.T, friction=out.friction.T,
               outputs=out.outputs.swapaxes(0, 1), theta=out.theta.swapaxes(0, 1),
               diverged=out.diverged, labels=("m",) + regressor.labels)
