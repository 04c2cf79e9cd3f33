# SPDX-License-Identifier: Apache-2.0
"""The offline loop: batching, divergence handling, seeded noise, the pure-Python fallback."""
from dataclasses import replace
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from friction_servo_ros.core.closed_loop import sample_times, simulate
from friction_servo_ros.core.controller import OUTPUTS, AdaptiveController, ControllerConfig
from friction_servo_ros.core.disturbance import Disturbance, MeasurementNoise
from friction_servo_ros.core.friction import FrictionCoefficients
from friction_servo_ros.core.metrics import run_metrics
from friction_servo_ros.core.plant import PlantConfig, ServoPlant
from friction_servo_ros.core.regressors import Regressor
from friction_servo_ros.core.sweep import sweep
from friction_servo_ros.core.trajectory import Sinusoid

CASE3 = ControllerConfig(k1=80.0, gamma=10.0)
S3 = Regressor.named("case3")


def test_a_batch_equals_its_entries_run_alone():
    gains = np.array([10.0, 80.0, 200.0])
    batch = simulate(PlantConfig(), replace(CASE3, k1=gains), S3, Sinusoid(), 1.0, batch=3)
    for b, k1 in enumerate(gains):
        alone = simulate(PlantConfig(), replace(CASE3, k1=k1), S3, Sinusoid(), 1.0)
        np.testing.assert_array_equal(batch.outputs[:, b], alone.outputs[:, 0])
        np.testing.assert_array_equal(batch.theta[:, b], alone.theta[:, 0])


def test_sweep_gives_one_record_per_grid_point_matching_single_runs():
    records = sweep(PlantConfig(), CASE3, S3, Sinusoid(), 1.0, k1=[10.0, 80.0], gamma=[0.1, 10.0])
    assert [(r["k1"], r["gamma"]) for r in records] == [(10, 0.1), (10, 10), (80, 0.1), (80, 10)]
    alone = run_metrics(
        simulate(PlantConfig(), replace(CASE3, k1=80.0, gamma=0.1), S3, Sinusoid(), 1.0)
    )
    assert records[2]["rms_e"] == alone["rms_e"]
    assert records[3]["rms_e"] < records[0]["rms_e"]


def test_a_diverging_entry_is_flagged_and_stopped_while_the_rest_goes_on():
    nn = Regressor.rbf_grid(10, 10, (-0.5, 0.5), (-np.pi, np.pi))
    config = ControllerConfig(k1=10.0, gamma=np.array([[100.0], [0.0]]))  # paper NN gains at 1 kHz
    run = simulate(PlantConfig(), config, nn, Sinusoid(), 0.5, rate=1000.0, batch=2)
    assert run.diverged.tolist() == [True, False]
    assert np.all(np.isfinite(run.outputs)) and np.all(np.isfinite(run.x))
    assert run_metrics(run, 0)["diverged"] and not run_metrics(run, 1)["diverged"]


def test_noise_and_disturbance_are_seeded_and_bounded():
    plant = PlantConfig(disturbance=Disturbance(constant=0.2, amplitude=0.3, noise_std=1.0, seed=4,
                                                bound=0.6),
                        noise=MeasurementNoise(position_std=1e-5, velocity_std=1e-3, seed=9))
    first, again = (simulate(plant, CASE3, S3, Sinusoid(), 0.5) for _ in range(2))
    np.testing.assert_array_equal(first.x, again.x)
    other = simulate(replace(plant, noise=MeasurementNoise(1e-5, 1e-3, seed=10)), CASE3, S3,
                     Sinusoid(), 0.5)
    assert not np.array_equal(first.x, other.x)
    d = Disturbance(noise_std=5.0, bound=0.6, seed=4).signal()(np.linspace(0, 2, 20001))
    assert np.max(np.abs(d)) == pytest.approx(0.6)


def test_disturbance_does_not_depend_on_how_often_it_is_read():
    signal = Disturbance(noise_std=1.0, seed=3).signal
    t = np.linspace(0, 1, 1001)
    coarse = signal()(t)
    fine = signal()(np.linspace(0, 1, 10001))[::10]
    np.testing.assert_array_equal(coarse, fine)


def test_the_kernels_give_the_same_numbers_as_plain_python():
    """Numba is optional: with it disabled the same code runs interpreted, to the same result."""
    script = ("import json; from friction_servo_ros.core.closed_loop import simulate;"
              "from friction_servo_ros.core.controller import ControllerConfig as C;"
              "from friction_servo_ros.core.plant import PlantConfig as P;"
              "from friction_servo_ros.core.regressors import Regressor as R;"
              "from friction_servo_ros.core.trajectory import Sinusoid as S;"
              "r = simulate(P(), C(k1=80.0, gamma=10.0), R.named('case4'), S(), 0.05);"
              "print(json.dumps([r.u[:, 0].tolist(), r.theta[-1, 0].tolist()]))")
    results = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", script],
                check=True,
                text=True,
                capture_output=True,
                env={**os.environ, "NUMBA_DISABLE_JIT": flag},
            ).stdout
        )
        for flag in ("0", "1")
    ]
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(results[0][1], results[1][1], rtol=1e-12)


def test_the_nodes_path_one_sample_at_a_time_is_the_offline_loop():
    """Check that the nodes' path, one sample at a time, is the offline loop bit for bit.

    That is what the lockstep nodes do, without ROS: the law object updated once per sample
    (AdaptiveController.update, keeping its integral and estimates between calls), the plant
    measured once per sample and stepped from t_k = k T. Every feature on.
    """
    plant_config = PlantConfig(
        disturbance=Disturbance(constant=0.2, amplitude=0.4, frequency=3.0),
        noise=MeasurementNoise(position_std=1e-5, velocity_std=1e-3, seed=5),
    )
    control = ControllerConfig(k1=80.0, gamma=10.0, ki=100.0, k2=1.0, sigma=0.2, u_max=500.0)
    reference, duration, period_ns = Sinusoid(), 1.0, 1_000_000
    offline = simulate(plant_config, control, S3, reference, duration)
    law, plant = AdaptiveController(control, S3), ServoPlant(plant_config)
    u, theta = [], []
    for k in range(offline.t.size):
        t = k * period_ns / 1e9
        x, v = plant.measure()
        out = law.update(x, v, *reference(t), period_ns / 1e9)[0]
        plant.step(out[OUTPUTS.index("u")], period_ns / 1e9, t)
        u.append(out[OUTPUTS.index("u")])
        theta.append(law.theta[0].copy())
    np.testing.assert_array_equal(u, offline.u[:, 0])
    np.testing.assert_array_equal(theta, offline.theta[:, 0])
    assert np.any(offline.u_integral != 0) and np.any(np.abs(offline.u) == 500.0)


def test_a_duration_between_two_periods_is_sampled_as_the_nodes_run_it():
    """The lockstep plant runs until its stamp reaches the duration: 10.5 ms is 11 cycles.

    A static sweep's plateaus are held for their travel, and the whole lasts no whole number
    of periods; the offline loop rounded it to 10, and its fits differed from the nodes' in the
    eleventh digit.
    """
    for duration in (0.0105, 0.011, 0.0110000001):
        t, period = sample_times(duration, 1000.0)
        assert t.size == 11 and period == 1e-3, duration
    assert sample_times(0.0100000000001, 1000.0)[0].size == 10     # within a nanosecond


def test_a_batch_of_plants_is_each_plant_run_alone_bit_for_bit():
    """Check that each entry of a Monte Carlo batch is that plant's run alone, to the last bit.

    Every entry has its own mass, coefficients, fC drift, disturbance and noise.
    """
    plants = [
        PlantConfig(
            mass=m,
            friction=FrictionCoefficients(fc=fc, sigma0=s0),
            fc_drift=drift,
            disturbance=Disturbance(amplitude=a, noise_std=0.1, seed=seed),
            noise=MeasurementNoise(position_std=1e-6, velocity_std=1e-4, seed=seed),
        )
        for m, fc, s0, drift, a, seed in [
            (1.0, 1.0, 1e5, 0.0, 0.0, 0),
            (0.6, 1.4, 3e4, 0.1, 0.5, 1),
            (1.8, 0.7, 2e5, -0.05, 1.0, 2),
        ]
    ]
    control = ControllerConfig(k1=80.0, gamma=10.0, sigma=0.1)
    batch = simulate(plants, control, S3, Sinusoid(), 0.3, keep_theta=False)
    assert batch.theta.shape == (1, 3, S3.size + 1)
    for b, plant in enumerate(plants):
        alone = simulate(plant, control, S3, Sinusoid(), 0.3)
        np.testing.assert_array_equal(batch.outputs[:, b], alone.outputs[:, 0])
        np.testing.assert_array_equal(batch.friction[:, b], alone.friction[:, 0])
        np.testing.assert_array_equal(batch.theta[-1, b], alone.theta[-1, 0])
    assert len({float(batch.u[-1, b]) for b in range(3)}) == 3     # the plants differ


def test_a_batch_of_plants_shares_one_friction_model():
    with pytest.raises(ValueError, match="friction_model"):
        simulate([PlantConfig(), PlantConfig(friction_model="tustin")], ControllerConfig(), S3,
                 Sinusoid(), 0.01)
