"""GNSS/IMU observations of frame images as recorded: lever arm, strip shift and drift, boresight.

The observation equation against its formula and finite differences; simulated blocks
(``pushbroom.simulate.frame_block`` with a lever arm, a boresight and per-strip GNSS errors)
adjusted from their project folders recover the truth within 3 posterior sigmas; direct
georeferencing without control; the reader's refusals.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from frame.adjustment.manifolds import PositionRotation
from frame.gnss_imu import GNSS_IMU_DATA, gnss_imu_kind
from frame.rotation import opk_from_rotation, rotation_matrix
from helpers.kind_jacobians import assert_jacobians_match
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.cli import main
from pushbroom.project import read_project
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

LEVER = (0.3, -0.2, 1.0)          # m: the antenna a metre above the camera
BORESIGHT = (0.1, -0.08, 0.05)    # deg


def _random_inputs(rng, n):
    opk = np.column_stack([rng.uniform(-0.2, 0.2, n), rng.uniform(-0.2, 0.2, n), rng.uniform(-np.pi, np.pi, n)])
    pose = PositionRotation.from_opk(rng.uniform(-500, 500, (n, 3)) + [0, 0, 1500], opk)
    lever = rng.normal(0, 0.5, (n, 3))
    boresight = rng.normal(0, 0.01, (n, 3))
    strip = np.column_stack([rng.normal(0, 0.2, (n, 3)), rng.normal(0, 1e-3, (n, 3))])
    data = GNSS_IMU_DATA.pack(n, position=rng.uniform(-500, 500, (n, 3)), opk=rng.uniform(-1, 1, (n, 3)),
                              dt=rng.uniform(-30, 30, n))
    return [pose, lever, boresight, strip], data


def test_the_observation_equation_is_its_formula(rng):
    (pose, lever, boresight, strip), data = _random_inputs(rng, 20)
    residual, _ = gnss_imu_kind().evaluate([pose, lever, boresight, strip], data)
    f = GNSS_IMU_DATA
    m = pose[:, 3:12].reshape(-1, 3, 3)
    antenna = (pose[:, :3] + np.einsum("nji,nj->ni", m, lever) + strip[:, :3]
               + strip[:, 3:] * f.column(data, "dt"))
    imu = np.swapaxes(rotation_matrix(*boresight.T), -1, -2) @ m
    d = np.stack(opk_from_rotation(imu), axis=1) - f.column(data, "opk")
    np.testing.assert_allclose(residual[:, :3], antenna - f.column(data, "position"), atol=1e-9)
    np.testing.assert_allclose(residual[:, 3:], np.arctan2(np.sin(d), np.cos(d)), atol=1e-12)


def test_the_jacobians_match_finite_differences(rng):
    values, data = _random_inputs(rng, 12)
    steps = [[1e-3] * 3 + [1e-6] * 3, [1e-4] * 3, [1e-6] * 3, [1e-4] * 3 + [1e-6] * 3]
    assert_jacobians_match(gnss_imu_kind(), values, data, steps)


def _adjust(folder):
    block = read_project(folder)
    result = adjust_project_block(block)
    truth = json.loads((folder / "truth" / "gnss_imu.json").read_text())
    return result, truth


def _within(estimate, sigma, free, truth, k=3.0):
    estimate, sigma, truth = (np.asarray(v, float) for v in (estimate, sigma, truth))
    return np.all(np.abs(estimate - truth)[free] <= k * sigma[free])


def test_a_block_with_lever_arm_boresight_and_strip_shifts_is_adjusted_to_its_truth(tmp_path):
    """Issue acceptance: a 1 m lever arm (measured, given), a 0.1 deg boresight and 10 cm GNSS
    offsets per strip (both free), 4 corner control points: the boresight and the offsets within
    3 sigma, the check points within their posterior precision."""
    spec = FrameBlockSpec(lever_arm_m=LEVER, imu_boresight_deg=BORESIGHT, gnss_strip_shift_m=0.1,
                          gnss_imu_free=("boresight",), strip_correction="shift", control_points=4, seed=3)
    simulate_frame_block(spec, tmp_path)
    result, truth = _adjust(tmp_path)
    part = result.components["frame"]
    bore = part["imu_boresight"]
    assert _within(np.degrees(bore["values"][0]), np.degrees(bore["sigma"][0]), bore["free"][0], truth["boresight_deg"])
    assert np.all(np.degrees(bore["sigma"][0]) < 0.005)  # degrees: 0.1 deg is found to a few thousandths
    strips = part["gnss_strips"]
    assert strips["ids"] == truth["strips"]
    assert _within(strips["values"][:, :3], strips["sigma"][:, :3], strips["free"][:, :3], truth["strip_shift_m"])
    np.testing.assert_array_equal(part["gnss_lever_arm"]["values"][0], LEVER)  # given, fixed
    # the check points: their RMSE within 1.5 times their mean posterior sigma
    checks = result.bundle.check_index
    sigma = np.sqrt(np.mean(result.points_sigma[checks] ** 2, axis=0))
    rmse = np.array([result.check["rmse"][a] for a in "xyz"])
    assert np.all(rmse < 1.5 * sigma + 0.01), (rmse, sigma)


def test_everything_free_stays_within_three_sigma(tmp_path):
    """Lever arm, boresight and strip shifts all free: the lever arm and the shifts are hardly
    separable in a block flown at a constant attitude per strip (large sigmas), but consistent."""
    spec = FrameBlockSpec(lever_arm_m=LEVER, imu_boresight_deg=BORESIGHT, gnss_strip_shift_m=0.1,
                          gnss_imu_free=("lever_arm", "boresight"), strip_correction="shift", control_points=4, seed=3)
    simulate_frame_block(spec, tmp_path)
    result, truth = _adjust(tmp_path)
    part = result.components["frame"]
    for name, true in (("gnss_lever_arm", [truth["lever_arm_m"]]), ("imu_boresight", [np.radians(truth["boresight_deg"])]),
                       ("gnss_strips", np.hstack([truth["strip_shift_m"], truth["strip_drift_m_s"]]))):
        p = part[name]
        assert _within(p["values"], p["sigma"], p["free"], true), name


def test_shift_and_drift_per_strip(tmp_path):
    spec = FrameBlockSpec(lever_arm_m=LEVER, gnss_strip_shift_m=0.1, gnss_strip_drift_m_s=0.02,
                          strip_correction="shift_drift", control_points=6, seed=5)
    simulate_frame_block(spec, tmp_path)
    result, truth = _adjust(tmp_path)
    strips = result.components["frame"]["gnss_strips"]
    true = np.hstack([truth["strip_shift_m"], truth["strip_drift_m_s"]])
    assert _within(strips["values"], strips["sigma"], strips["free"], true)
    assert np.max(np.abs(true[:, 3:])) > 5 * np.max(strips["sigma"][:, 3:])  # the drifts are really determined


def test_direct_georeferencing_without_control(tmp_path):
    """Lever arm and boresight known, no strip errors, no control points: the GNSS positions place
    the block, the check points within their posterior precision."""
    spec = FrameBlockSpec(lever_arm_m=LEVER, imu_boresight_deg=BORESIGHT, control_points=0, seed=4)
    simulate_frame_block(spec, tmp_path)
    assert main(["adjust", str(tmp_path), "--quiet"]) == 0
    result, _ = _adjust(tmp_path)
    checks = result.bundle.check_index
    sigma = np.sqrt(np.mean(result.points_sigma[checks] ** 2, axis=0))
    rmse = np.array([result.check["rmse"][a] for a in "xyz"])
    assert np.all(rmse < 1.5 * sigma + 0.01), (rmse, sigma)
    # the same block read as if the observations were of the perspective centre is off by the lever arm
    text = (tmp_path / "project.toml").read_text()
    start = text.index("[gnss_imu]")
    (tmp_path / "project.toml").write_text(text[:start])
    wrong = adjust_project_block(read_project(tmp_path))
    assert wrong.check["rmse"]["z"] > 0.5


def test_free_strip_shifts_need_control(tmp_path, capsys):
    spec = FrameBlockSpec(lever_arm_m=LEVER, gnss_strip_shift_m=0.1, strip_correction="shift", control_points=0, seed=2)
    simulate_frame_block(spec, tmp_path)
    assert main(["adjust", str(tmp_path), "--quiet"]) == 3
    assert "datum" in capsys.readouterr().err


@pytest.mark.parametrize("edit, message", [
    (lambda toml, csv: (toml.replace('strip_correction = "shift"', 'strip_correction = "shift_drift"'),
                        csv), None),
    (lambda toml, csv: (toml, "\n".join(",".join(line.split(",")[:-2]) for line in csv.splitlines()) + "\n"),
     "expected the column 'strip'"),
    (lambda toml, csv: (toml.replace('free = [\n    "boresight",\n]', 'free = [\n    "lever",\n]'), csv),
     "gnss_imu.free"),
    (lambda toml, csv: (toml.replace("strip_correction = \"shift\"", "strip_correction = \"drift\""), csv),
     "gnss_imu.strip_correction"),
    (lambda toml, csv: (toml, csv.replace(",0.05,0.05,0.05,", ",0,0,0,")), "not 0 (a fixed exterior orientation)"),
])
def test_the_reader_refuses_what_it_cannot_use(tmp_path, capsys, edit, message):
    spec = FrameBlockSpec(lever_arm_m=LEVER, imu_boresight_deg=BORESIGHT, gnss_strip_shift_m=0.1,
                          gnss_imu_free=("boresight",), strip_correction="shift", control_points=4, seed=3)
    simulate_frame_block(spec, tmp_path)
    toml, csv = edit((tmp_path / "project.toml").read_text(), (tmp_path / "images.csv").read_text())
    (tmp_path / "project.toml").write_text(toml)
    (tmp_path / "images.csv").write_text(csv)
    code = main(["adjust", str(tmp_path), "--quiet"])
    if message is None:
        assert code == 0  # shift_drift with the simulated times: read and adjusted
    else:
        assert code == 2 and message in capsys.readouterr().err
