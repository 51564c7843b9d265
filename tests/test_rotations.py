"""Hand-checked and round-trip tests of the rotation code (quaternions w, x, y, z)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pdc.data import rotations as rot

ORDERS = ["xyz", "yxz", "zxy", "xzy", "yzx", "zyx"]


def test_quat_mul_hand_computed():
    qz90 = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(rot.quat_rotate(qz90, np.array([1.0, 0, 0])), [0, 1, 0],
                               atol=1e-12)
    q180 = rot.quat_mul(qz90, qz90)
    np.testing.assert_allclose(q180, [0, 0, 0, 1], atol=1e-12)


def test_axis_angle_matches_scipy_and_round_trips():
    rng = np.random.default_rng(0)
    aa = rng.normal(size=(200, 3))
    aa *= (rng.uniform(0, 3.0, 200) / np.linalg.norm(aa, axis=1))[:, None]  # angles < pi
    ref = Rotation.from_rotvec(aa).as_matrix()
    np.testing.assert_allclose(rot.axis_angle_to_matrix(aa), ref, atol=1e-12)
    np.testing.assert_allclose(rot.quat_to_axis_angle(rot.axis_angle_to_quat(aa)), aa,
                               atol=1e-9)
    np.testing.assert_allclose(rot.axis_angle_to_quat(np.zeros(3)), [1, 0, 0, 0])


def test_matrix_quat_round_trip():
    rng = np.random.default_rng(1)
    q = rot.quat_normalize(rng.normal(size=(500, 4)))
    m = rot.quat_to_matrix(q)
    np.testing.assert_allclose(m, Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix(), atol=1e-12)
    back = rot.matrix_to_quat(m)
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=-1)), 1.0, atol=1e-12)
    assert np.all(back[:, 0] >= 0)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_matches_scipy_intrinsic(order):
    rng = np.random.default_rng(2)
    angles = rng.uniform(-1.5, 1.5, size=(300, 3))
    m = rot.euler_to_matrix(angles, order)
    np.testing.assert_allclose(m, Rotation.from_euler(order.upper(), angles).as_matrix(),
                               atol=1e-12)
    np.testing.assert_allclose(rot.matrix_to_euler(m, order), angles, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_gimbal_lock_still_reconstructs(order):
    angles = np.array([[0.3, np.pi / 2, -0.2], [0.1, -np.pi / 2, 0.4]])
    m = rot.euler_to_matrix(angles, order)
    np.testing.assert_allclose(rot.euler_to_matrix(rot.matrix_to_euler(m, order), order), m,
                               atol=1e-9)


def test_slerp_halfway_and_shortest_path():
    a = np.array([1.0, 0, 0, 0])
    b = np.array([np.cos(0.5), 0, 0, np.sin(0.5)])  # 1 rad about z
    mid = rot.quat_slerp(a, b, 0.5)
    np.testing.assert_allclose(rot.quat_to_axis_angle(mid), [0, 0, 0.5], atol=1e-12)
    mid_neg = rot.quat_slerp(a, -b, 0.5)  # same rotation, other hemisphere
    np.testing.assert_allclose(np.abs(np.sum(mid_neg * mid)), 1.0, atol=1e-12)


def test_angular_velocity_of_constant_spin():
    dt, w = 1 / 30, np.array([0.0, 0.0, 2.0])
    t = np.arange(10) * dt
    q = rot.axis_angle_to_quat(t[:, None] * w)
    np.testing.assert_allclose(rot.quat_log_velocity(q, dt), np.tile(w, (10, 1)), atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_equals_the_matrix_route(order):
    rng = np.random.default_rng(3)
    q = rot.quat_normalize(rng.normal(size=(400, 4)))
    np.testing.assert_allclose(rot.quat_to_euler(q, order),
                               rot.matrix_to_euler(rot.quat_to_matrix(q), order), atol=1e-9)
