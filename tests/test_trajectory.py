"""Truth against independent references: scipy's rotations, integration of the body rates,
and closed-form gravity and field vectors."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fixahrs import frames
from fixahrs.trajectory import SCENARIOS, AngleMotion, MagField, Scenario, truth, truth_at

pytestmark = pytest.mark.host


@pytest.mark.parametrize("name,seconds", [("static", 2), ("tilted", 2), ("thesis", 20),
                                          ("aerobatic", 20)])
def test_integrating_body_rates_reproduces_attitude(name, seconds):
    """q(t + dt) = q(t) * exp(omega(t + dt/2) dt): body rates compose on the right."""
    dt = 1e-3
    tr = truth(name, seconds, 1 / dt)
    mid = truth_at(name, (np.arange(len(tr.t_s)) + 0.5) * dt)
    steps = Rotation.from_rotvec(mid.rate_body_rads * dt)
    r = frames.rotation_from_quat(tr.q[0])
    integrated = np.empty_like(tr.q)
    for k in range(len(tr.t_s)):
        integrated[k] = r.as_quat(scalar_first=True)
        r = r * steps[k]
    assert frames.angle_between_deg(integrated, tr.q).max() < 1e-3


# six-position holds the nose exactly up and down, where scipy warns of gimbal lock and
# puts the whole turn into yaw, roll 0; the truth's angles must (and do) read the same there
@pytest.mark.filterwarnings("ignore:Gimbal lock detected:UserWarning")
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_angles_agree_with_scipy(name):
    tr = truth(name, 30, 200)
    ypr = Rotation.from_quat(tr.q, scalar_first=True).as_euler("ZYX", degrees=True)
    assert np.abs(frames.wrap_deg(ypr - tr.ypr_deg)).max() < 1e-9
    assert np.allclose(np.linalg.norm(tr.q, axis=1), 1.0)
    assert (tr.q[:, 0] >= 0).all()


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_specific_force_closed_form(name):
    """f = R^T (0, 0, -1) g written out: (sin th, -cos th sin ph, -cos th cos ph)."""
    tr = truth(name, 20, 100)
    th, ph = np.radians(tr.ypr_deg[:, 1]), np.radians(tr.ypr_deg[:, 2])
    expected = np.stack([np.sin(th), -np.cos(th) * np.sin(ph), -np.cos(th) * np.cos(ph)], -1)
    assert np.abs(tr.accel_body_g - expected).max() < 1e-12


def test_level_board_sees_gravity_and_field():
    tr = truth("static", 1, 10, MagField(48.0, 65.0, 0.0))
    assert np.allclose(tr.accel_body_g, [0, 0, -1])
    f, i = 48.0, np.radians(65.0)
    assert np.allclose(tr.mag_body_ut, [f * np.cos(i), 0, f * np.sin(i)])
    assert np.allclose(frames.body_to_chip(tr.accel_body_g), [0, 0, 1])  # frames.md


def test_heading_east_and_declination():
    """Nose east: north, where the field points, is to the left (-y). Nose along the
    declination: the field lies in the body's x-z plane."""
    east = truth_at(Scenario("east", "", yaw=AngleMotion(offset_deg=90.0)), [0.0],
                    MagField(50, 60, 0))
    assert np.allclose(east.mag_body_ut[0], [0.0, -25.0, 50 * np.sin(np.radians(60))])
    b = MagField(50, 60, 12.5)
    along = truth_at(Scenario("d", "", yaw=AngleMotion(offset_deg=12.5)), [0.0], b)
    assert abs(along.mag_body_ut[0, 1]) < 1e-12 and along.mag_body_ut[0, 0] > 0
    assert np.allclose(b.ned_ut(), 50 * np.array([np.cos(np.radians(60)) * np.cos(np.radians(12.5)),
                                                  np.cos(np.radians(60)) * np.sin(np.radians(12.5)),
                                                  np.sin(np.radians(60))]))


def test_tilted_and_thesis_amplitudes():
    assert np.allclose(truth("tilted", 1, 10).ypr_deg, [30, 20, -15])
    tr = truth("thesis", 20, 1000)
    assert np.allclose(np.abs(tr.ypr_deg).max(axis=0), [10, 1.5, 0.3], rtol=1e-4)
    assert np.allclose(tr.ypr_deg[0], 0)


def test_aerobatic_envelope():
    tr = truth("aerobatic", 60, 1000)
    rates_dps = np.degrees(np.linalg.norm(tr.rate_body_rads, axis=1))
    assert rates_dps.max() < 400
    assert np.allclose(tr.ypr_deg[0], 0) and rates_dps[0] == 0  # starts still
    yaw_turned = np.degrees(np.unwrap(np.radians(tr.ypr_deg[:, 0])))
    assert yaw_turned[-1] - yaw_turned[0] > 2 * 360
    assert tr.ypr_deg[:, 1].max() > 79.9 and tr.ypr_deg[:, 1].min() < -79.9
    assert np.abs(tr.ypr_deg[:, 2]).max() > 140


def test_frames_helpers():
    v = np.array([[1.0, 2.0, 3.0]])
    assert np.allclose(frames.chip_to_body(frames.body_to_chip(v)), v)
    assert np.allclose(frames.chip_to_ak(v), [[2.0, 1.0, -3.0]])
    assert np.allclose(frames.ak_to_chip(frames.chip_to_ak(v)), v)
    ypr = np.array([[-170.0, 45.0, 120.0], [10.0, -30.0, -60.0]])
    assert np.allclose(frames.ypr_deg_from_quat(frames.quat_from_ypr_deg(ypr)), ypr)
    assert np.allclose(frames.wrap_deg([180.0, -180.0, 190.0, 359.0]), [-180, -180, -170, -1])
    q = frames.quat_from_ypr_deg([[0, 0, 0], [0, 0, 0]])
    q2 = frames.quat_from_ypr_deg([[30, 0, 0], [0, 0, -5]])
    assert np.allclose(frames.angle_between_deg(q, q2), [30, 5])


def test_field_at_a_place():
    """Kyiv, the thesis's site: about 51 uT, dipping 67.6 deg, declination 8.4 deg east in
    2025 (the thesis hard-coded 7.33 deg from an older epoch)."""
    kyiv = MagField.at(50.45, 30.52, 0.0, 2025.0)
    assert kyiv.strength_ut == pytest.approx(50.9, abs=0.5)
    assert kyiv.inclination_deg == pytest.approx(67.6, abs=0.5)
    assert kyiv.declination_deg == pytest.approx(8.4, abs=0.5)
