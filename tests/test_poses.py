import numpy as np
import pytest

from pushplan.geometry.poses import (
    quat_conj,
    quat_from_axis_angle,
    quat_mul,
    quat_to_mat,
    random_poses,
    random_quat,
    rho,
    rho_to,
    rotate,
    rotation_distance,
    rotation_error_deg,
    translation_error,
)

L = 0.78
LOW, HIGH = np.array([-0.25, -0.3, 0.0]), np.array([0.25, 0.3, 0.2])


@pytest.fixture
def poses():
    return random_poses(np.random.default_rng(0), 500, LOW, HIGH)


def test_rho_is_zero_on_the_diagonal(poses):
    assert np.allclose(rho(poses, poses, L), 0.0, atol=1e-7)


def test_rho_is_symmetric(poses):
    other = poses[::-1]
    assert np.allclose(rho(poses, other, L), rho(other, poses, L))


def test_q_and_minus_q_are_the_same_rotation(poses):
    flipped = poses.copy()
    flipped[:, 3:] *= -1
    assert np.allclose(rho(poses, flipped, L), 0.0, atol=1e-7)
    assert np.allclose(rho(poses[:-1], flipped[1:], L), rho(poses[:-1], poses[1:], L))


def test_rho_lies_in_unit_range_inside_the_workspace(poses):
    d = rho(poses[:, None], poses[None], float(np.linalg.norm(HIGH - LOW)))
    assert d.min() >= 0.0 and d.max() <= 1.0


def test_rotation_distance_is_normalised_half_angle():
    q0 = np.array([1.0, 0, 0, 0])
    for angle in (0.0, 0.3, np.pi / 2, np.pi):
        q = quat_from_axis_angle([0, 1, 0], angle)
        # acos(|q.q'|) is half the rotation angle; eq. (2) maps [0, pi/2] to [0, 1].
        assert rotation_distance(q0, q) == pytest.approx(angle / np.pi, abs=1e-9)
        assert rotation_error_deg(np.r_[0, 0, 0, q0], np.r_[0, 0, 0, q]) == pytest.approx(np.degrees(angle))


def test_rho_weights_rotation_and_translation_equally():
    a = np.array([0, 0, 0, 1.0, 0, 0, 0])
    b = np.r_[0.1, 0, 0, quat_from_axis_angle([0, 0, 1], np.pi / 2)]
    assert rho(a, b, L) == pytest.approx(0.5 * 0.5 + 0.5 * 0.1 / L)
    assert translation_error(a, b) == pytest.approx(0.1)


def test_scalar_rho_matches_vectorised(poses):
    target = poses[0]
    fast = rho_to(target, L)
    assert np.allclose([fast(p) for p in poses], rho(poses, target, L), atol=1e-12)


@pytest.mark.parametrize("symmetry", ["none", "yaw", "box"])
def test_position_only_rho_is_the_position_half_whatever_the_turn(poses, symmetry):
    target = poses[0]
    position = rho_to(target, L, symmetry, position_only=True)
    assert np.allclose([position(p) for p in poses], 0.5 * translation_error(poses, target) / L, atol=1e-12)
    turned = np.r_[target[:3], quat_mul(quat_from_axis_angle([0, 1, 0], 2.0), target[3:])]
    assert position(turned) == 0.0 and rho_to(target, L, symmetry)(turned) > 0.1  # the turn alone counts for nothing


def test_quaternion_round_trips():
    rng = np.random.default_rng(1)
    q = random_quat(rng, 100)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    ident = quat_mul(q, quat_conj(q))
    assert np.allclose(np.abs(ident[:, 0]), 1.0)
    v = rng.normal(size=(100, 3))
    back = rotate(quat_conj(q), rotate(q, v))
    assert np.allclose(back, v)
    assert np.allclose(quat_to_mat(q[0]) @ v[0], rotate(q[0], v[0]))


def test_random_rotations_are_uniform():
    # For uniform rotations, the rotated z axis is uniform on the sphere: mean 0, E[z^2] = 1/3.
    q = random_quat(np.random.default_rng(2), 20000)
    z = rotate(q, np.array([0, 0, 1.0]))
    assert np.allclose(z.mean(axis=0), 0.0, atol=0.02)
    assert np.allclose((z**2).mean(axis=0), 1 / 3, atol=0.02)


def test_a_goal_region_holds_the_poses_within_both_tolerances_and_its_symmetry():
    from pushplan.geometry.poses import GoalRegion, yaw_quat

    centre = np.array([0.1, 0.2, 0.03, 1.0, 0.0, 0.0, 0.0])
    region = GoalRegion(centre, 0.01, 5.0)
    moved, turned = centre.copy(), centre.copy()
    moved[0] += 0.009
    turned[3:] = yaw_quat(np.radians(4.9))
    assert centre in region and moved in region and turned in region
    moved[0] += 0.002
    assert moved not in region
    half_turn = centre.copy()
    half_turn[3:] = yaw_quat(np.pi)
    assert half_turn not in region and half_turn in GoalRegion(centre, 0.01, 5.0, "box")
    half_turn[3:] *= -1  # q and -q are one rotation
    assert half_turn in GoalRegion(centre, 0.01, 5.0, "box")
