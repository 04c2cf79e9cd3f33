# SPDX-License-Identifier: Apache-2.0
"""Many configurations of one regressor set in one batched run: a k1 x Gamma grid."""
from __future__ import annotations

from dataclasses import replace
import itertools

import numpy as np

from .closed_loop import DEFAULT_RATE, simulate
from .controller import ControllerConfig
from .metrics import run_metrics
from .plant import PlantConfig
from .regressors import Regressor


def sweep(plant: PlantConfig, controller: ControllerConfig, regressor: Regressor, reference,
          duration: float, k1, gamma, rate: float = DEFAULT_RATE) -> list[dict]:
    """Run every (k1, Gamma) pair of the grid at once; one metrics record per pair, in grid order.

    Each Gamma value is used for every entry of [m^; P^], as in section 4.
    """
    grid = list(
        itertools.product(np.atleast_1d(k1).astype(float), np.atleast_1d(gamma).astype(float))
    )
    if not grid:
        raise ValueError("an empty sweep: give at least one k1 and one gamma")
    k1s, gammas = (np.array(column) for column in zip(*grid))
    batch = replace(controller, k1=k1s, gamma=gammas[:, None])
    run = simulate(plant, batch, regressor, reference, duration, rate, batch=len(grid))
    return [{"k1": float(k), "gamma": float(g), **run_metrics(run, b)}
            for b, (k, g) in enumerate(grid)]
