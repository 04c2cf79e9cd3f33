# SPDX-License-Identifier: Apache-2.0
"""The offline closed loop of a robot arm: ArmPlant, each joint's reference, ArmLaws.

Per sample k, as closed_loop.py has it for an axis: measure (q, q') at t_k, run every joint's
law with the rigid-body term, and hold the commands over [t_k, t_k + T] while the plant takes
its sub-steps; with a command delay, the command of t_k acts from t_k + delay (command_hold.py).
Arrays are time first and the joint second.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .arm_law import ArmLaws
from .arm_plant import ArmPlant
from .closed_loop import sample_times
from .command_hold import CommandDelay, DelayLine
from .controller import FAULT_OUT, OUTPUTS, U


@dataclass
class ArmRun:
    t: np.ndarray             # (K,) sample times
    xd: np.ndarray            # (K, N) each joint's reference, velocity, acceleration
    vd: np.ndarray
    ad: np.ndarray
    x: np.ndarray             # (K, N) measured position and velocity
    v: np.ndarray
    friction: np.ndarray      # (K, N) the plant's true friction at t_k
    outputs: np.ndarray       # (K, N, len(OUTPUTS)) every term of each joint's law
    pi: np.ndarray            # (K, P) pi^ of dynamics: adaptive after sample k (else empty)
    diverged: np.ndarray      # (N,) bool: the joint's law faulted
    joints: tuple[str, ...]

    def __getattr__(self, name):
        """``run.e``, ``run.u``... : one column of ``outputs``, (K, N)."""
        if name in OUTPUTS:
            return self.outputs[:, :, OUTPUTS.index(name)]
        raise AttributeError(name)


def simulate_arm(plant: ArmPlant, laws: ArmLaws, references: Sequence[Callable],
                 duration: float, rate: float = 1000.0, command_delay: float = 0.0,
                 change: Callable[[int, ArmLaws], None] | None = None) -> ArmRun:
    """Run the arm's loop for ``duration`` s at ``rate``; ``references`` one per joint.

    ``change(k, laws)``, where given, is called before sample k's law: a live change (a gain,
    ``dynamics``) made at that sample.
    """
    if len(references) != plant.body.size:
        raise ValueError(f"{len(references)} references for {plant.body.size} joints")
    t, period = sample_times(duration, rate)
    reference = np.stack([np.stack(profile(t), axis=-1) for profile in references], axis=1)
    steps, joints = t.size, plant.body.size
    x, v, friction = (np.empty((steps, joints)) for _ in range(3))
    outputs = np.empty((steps, joints, len(OUTPUTS)))
    pi = np.empty((steps, laws.pi.size if laws.dynamics.mode == "adaptive" else 0))
    delay = CommandDelay.of(command_delay, round(period * 1e9), plant.substeps(period))
    line = DelayLine(delay, np.zeros(joints))
    for k in range(steps):
        if change is not None:
            change(k, laws)
        x[k], v[k], friction[k] = plant.q, plant.v, plant.friction
        rows = reference[k]
        outputs[k] = laws.update(plant.q.copy(), plant.v.copy(),
                                 (rows[:, 0], rows[:, 1], rows[:, 2]), period)
        if pi.shape[1]:
            pi[k] = laws.pi
        earlier, now = line.send(outputs[k, :, U].copy())
        plant.step(now, period, t[k], earlier, delay.switch)
    return ArmRun(t=t, xd=reference[:, :, 0], vd=reference[:, :, 1], ad=reference[:, :, 2],
                  x=x, v=v, friction=friction, outputs=outputs, pi=pi,
                  diverged=np.any(outputs[:, :, FAULT_OUT] != 0.0, axis=0),
                  joints=plant.body.names)
