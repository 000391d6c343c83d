"""The linear probes of ``telecatch probe`` on cases with known answers."""
from __future__ import annotations

import numpy as np
import pytest

from lerobot_telecatch.policies import linear_probe as lp


def test_ridge_recovers_a_linear_map_and_r2_scores_it():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 5))
    w = rng.normal(size=(5, 2))
    y = x @ w + np.array([1.0, -2.0])
    fit = lp.ridge_fit(x, y, l2=1e-8)
    np.testing.assert_allclose(fit[:-1], w, atol=1e-6)
    np.testing.assert_allclose(fit[-1], [1.0, -2.0], atol=1e-6)
    assert lp.r2_score(y, lp.ridge_predict(fit, x)) == pytest.approx(1.0)
    assert lp.r2_score(y, np.broadcast_to(y.mean(0), y.shape)) == pytest.approx(0.0)


def test_logistic_probe_separates_separable_classes_and_fails_on_noise():
    rng = np.random.default_rng(1)
    labels = rng.integers(0, 3, 600)
    centres = np.array([[4.0, 0], [0, 4.0], [-4.0, -4.0]])
    x = centres[labels] + rng.normal(size=(600, 2))
    w, b = lp.logistic_fit(x[:400], labels[:400], 3)
    assert lp.logistic_accuracy(w, b, x[400:], labels[400:]) > 0.97
    noise = rng.normal(size=(600, 2))
    w, b = lp.logistic_fit(noise[:400], labels[:400], 3)
    assert lp.logistic_accuracy(w, b, noise[400:], labels[400:]) < 0.5


def test_rotation_targets_and_angle_error():
    quats = np.array([[1.0, 0, 0, 0], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]])  # identity, 90 deg about z
    mats = lp.rotation_matrices(quats)
    np.testing.assert_allclose(mats[0], np.eye(3).ravel(), atol=1e-12)
    np.testing.assert_allclose(mats[1].reshape(3, 3), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(lp.rotation_matrices(-quats), mats)     # q and -q: one rotation
    err = lp.rotation_angle_error_deg(mats, mats[::-1])
    np.testing.assert_allclose(err, [90.0, 90.0], atol=1e-6)
    np.testing.assert_allclose(lp.rotation_angle_error_deg(mats, 2.0 * mats), [0.0, 0.0], atol=1e-5)  # projected


def test_standardiser_leaves_constant_features_finite():
    x = np.array([[1.0, 5.0], [3.0, 5.0]])
    np.testing.assert_allclose(lp.Standardiser.fit(x)(x), [[-1.0, 0.0], [1.0, 0.0]])
