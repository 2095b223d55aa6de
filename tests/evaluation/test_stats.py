import math
import subprocess
import sys

import numpy as np
import pytest

from srtd_torchrl.evaluation import bootstrap_iqm_ci, iqm, mean_ci95


def test_t_interval_on_known_numbers():
    # t_{0.975, 2} = 4.302653; std = 1; n = 3
    mean, half = mean_ci95([20.0, 21.0, 22.0])
    assert mean == 21.0 and half == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)
    # t_{0.975, 4} = 2.776445
    assert mean_ci95([1, 2, 3, 4, 5])[1] == pytest.approx(2.776445 * math.sqrt(2.5) / math.sqrt(5), rel=1e-6)


def test_single_seed_has_no_interval():
    assert math.isnan(mean_ci95([0.5])[1])
    with pytest.raises(ValueError):
        mean_ci95([])


def test_iqm_ignores_the_tails():
    assert iqm([0, 1, 2, 3, 4, 5, 6, 1000]) == pytest.approx(3.5)


def test_bootstrap_interval_contains_the_iqm_and_is_seeded():
    scores = np.random.default_rng(0).uniform(0, 100, size=(5, 10))
    value, low, high = bootstrap_iqm_ci(scores, reps=500, seed=1)
    assert low <= value <= high
    assert bootstrap_iqm_ci(scores, reps=500, seed=1) == (value, low, high)


def test_bootstrap_interval_is_the_percentiles_of_each_resamples_iqm():
    scores = np.random.default_rng(2).uniform(0, 100, size=(3, 10))
    rng = np.random.default_rng(7)
    resampled = [iqm(scores[rng.integers(0, 3, 3)]) for _ in range(200)]
    low, high = np.percentile(resampled, [2.5, 97.5])
    assert bootstrap_iqm_ci(scores, reps=200, seed=7) == pytest.approx((iqm(scores), low, high), rel=1e-12)


def test_starting_a_command_does_not_load_scipy():
    # scipy.stats adds over a second to each start of srtd-train / srtd-collect; it loads on first use.
    probe = "import sys, srtd_torchrl.train, data_collection.collect; print('scipy.stats' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
