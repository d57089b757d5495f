"""Success rates and diversity against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from gmpp_data.geometry.rotation import rot6d_from_matrix
from gmpp_data.simulation import (
    diversity,
    dro_diversity,
    euler_form,
    joint_diversity,
    success_rates,
    wrap_angle,
)


def test_success_rates_per_hand_object_and_overall():
    records = [
        {"index": 0, "hand": "a", "object": "x", "success": True},
        {"index": 1, "hand": "a", "object": "x", "success": False},
        {"index": 2, "hand": "a", "object": "y", "success": True},
        {"index": 3, "hand": "b", "object": "x", "success": False},
    ]
    rates, counts = success_rates(records)
    assert rates["overall"] == 0.5
    assert rates["per_hand"] == {"a": 2 / 3, "b": 0.0}
    assert rates["per_object"] == {"x": 1 / 3, "y": 1.0}
    assert rates["per_hand_object"] == {"a": {"x": 0.5, "y": 1.0}, "b": {"x": 0.0}}
    assert counts["overall"] == {"grasps": 4, "succeeded": 2}
    assert counts["per_hand"]["a"] == {"grasps": 3, "succeeded": 2}
    assert success_rates([])[0]["overall"] is None


def _q(t, rotation, joints):
    r6 = rot6d_from_matrix(torch.as_tensor(rotation)).numpy()
    return np.concatenate([t, r6, joints])


def test_joint_diversity_is_mean_unbiased_std():
    q = np.array([_q(np.zeros(3), np.eye(3), j) for j in ([0.0, 1.0], [0.2, 1.0], [0.4, 0.4])])
    # joint 0: values 0, .2, .4 -> std (n-1) 0.2; joint 1: 1, 1, .4 -> std sqrt(0.12) = 0.3464
    assert joint_diversity(q) == pytest.approx((0.2 + math.sqrt(0.12)) / 2)
    assert joint_diversity(q[:1]) is None


def test_dro_diversity_uses_wrapped_xyz_euler():
    angles = [(0.1, 0.2, 3.1), (0.1, 0.2, -3.1), (0.3, -0.1, 0.0)]
    q = np.array([_q(np.array([0.01 * i, 0, 0]), Rotation.from_euler("XYZ", a).as_matrix(), [0.1 * i]) for i, a in enumerate(angles)])
    form = euler_form(q)
    np.testing.assert_allclose(form[:, 3:6], angles, atol=1e-9)
    expected = np.mean(np.std(np.array([[0.01 * i, 0, 0, *a, 0.1 * i] for i, a in enumerate(angles)]), axis=0, ddof=1))
    assert dro_diversity(q) == pytest.approx(expected)


def test_wrap_angle_half_open_interval():
    np.testing.assert_allclose(wrap_angle([math.pi, -math.pi, 3 * math.pi, 0.5, -4.0]), [math.pi, math.pi, math.pi, 0.5, -4.0 + 2 * math.pi])


def test_diversity_counts_only_successful_grasps():
    q_of = {0: _q(np.zeros(3), np.eye(3), [0.0]), 1: _q(np.zeros(3), np.eye(3), [1.0]), 2: _q(np.zeros(3), np.eye(3), [5.0])}
    records = [{"index": 0, "hand": "h", "success": True}, {"index": 1, "hand": "h", "success": True}, {"index": 2, "hand": "h", "success": False}]
    out = diversity(records, q_of)["h"]
    assert out["successful"] == 2 and out["joint_std"] == pytest.approx(np.std([0.0, 1.0], ddof=1))
