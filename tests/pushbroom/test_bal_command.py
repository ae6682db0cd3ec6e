"""``pushbroom bal FILE [--json]`` on a small synthetic file, on bad input, and on Dubrovnik-16."""

from __future__ import annotations

import json
import numpy as np
import pytest

from frame.bal import project_bal, simulate_bal, write_bal
from helpers.shared_data import shared_data
from pushbroom.cli import main


def test_json_line(tmp_path, capsys):
    _, start = simulate_bal(n_cameras=5, n_points=40, seed=3, noise_px=0.5)
    path = tmp_path / "small.txt.bz2"
    write_bal(path, start)
    assert main(["bal", str(path), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    result = json.loads(out[0])
    assert set(result) == {"initial_cost", "final_cost", "iterations", "seconds"}
    assert set(result["seconds"]) == {"total", "jacobian", "normal_equations", "linear_solve"}
    predicted = project_bal(start.cameras, start.points, start.camera_index, start.point_index)
    assert np.isclose(result["initial_cost"], 0.5 * np.sum((predicted - start.observations) ** 2), rtol=1e-10)
    # Noise of 0.5 px on 400 observations (2 coordinates each), 5 * 9 + 40 * 3 - 7 unknowns:
    # the final cost is about 1/2 sigma^2 times the redundancy.
    redundancy = 2 * 200 - (5 * 9 + 40 * 3 - 7)
    assert 0.5 * 0.25 * redundancy * 0.5 < result["final_cost"] < 0.5 * 0.25 * redundancy * 1.6
    parts = result["seconds"]
    assert parts["total"] >= parts["jacobian"] + parts["normal_equations"] + parts["linear_solve"] > 0


def test_text_output(tmp_path, capsys):
    _, start = simulate_bal(n_cameras=3, n_points=20, seed=8)
    path = tmp_path / "small.txt"
    write_bal(path, start)
    assert main(["bal", str(path)]) == 0
    out = capsys.readouterr().out
    for words in ("initial cost", "final cost", "iterations", "normal equations/Schur", "linear solve"):
        assert words in out


def test_statistics_option(tmp_path, capsys):
    """``--statistics``: sigma0 (the simulated noise is 0.5 px, the a priori sigma 1 px) and the tests."""
    _, start = simulate_bal(n_cameras=5, n_points=40, seed=3, noise_px=0.5)
    path = tmp_path / "small.txt"
    write_bal(path, start)
    assert main(["bal", str(path), "--json", "--statistics"]) == 0
    result = json.loads(capsys.readouterr().out.strip())
    stats = result["statistics"]
    redundancy = 2 * 200 - (5 * 9 + 40 * 3 - 7)
    assert stats["redundancy"] == redundancy and 0.35 < stats["sigma0"] < 0.65
    assert np.isclose(stats["sigma0"], np.sqrt(2 * result["final_cost"] / redundancy), rtol=1e-9)
    assert stats["tested"] > 0.9 * 400 and 0 < stats["mean_redundancy_number"] < 1
    assert "statistics" in result["seconds"]
    assert main(["bal", str(path), "--statistics"]) == 0
    out = capsys.readouterr().out
    assert "sigma0" in out and "minimal datum" in out and "|w| > 3.29" in out


def test_bad_file_exit_code(tmp_path, capsys):
    path = tmp_path / "bad.txt"
    path.write_text("1 1 1\n0 3 1.0 2.0\n" + "0\n" * 12)
    assert main(["bal", str(path)]) == 2
    err = capsys.readouterr().err
    assert "line 2" in err and "point index" in err


def test_dubrovnik_16_reaches_the_published_cost(capsys):
    """Initial 4.185660e+06 and the final cost Ceres reaches, 1.803390e+04, in <= 10 iterations."""
    dubrovnik = shared_data("bal", "problem-16-22106-pre.txt.bz2")
    assert main(["bal", str(dubrovnik), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert f"{result['initial_cost']:.6e}" == "4.185660e+06"
    assert f"{result['final_cost']:.3e}" == "1.803e+04"
    assert abs(result["final_cost"] - 1.803390e04) < 0.5
    assert result["iterations"] <= 10


def test_iteration_budget_and_bad_argument(tmp_path, capsys):
    _, start = simulate_bal(n_cameras=3, n_points=20, seed=8)
    path = tmp_path / "small.txt"
    write_bal(path, start)
    assert main(["bal", str(path), "--max-iterations", "1", "--json"]) == 1  # ran, not converged
    captured = capsys.readouterr()
    assert json.loads(captured.out)["iterations"] == 1
    assert "maximum number of iterations" in captured.err
    assert main(["bal", str(path), "--max-iterations", "0"]) == 2
    assert "--max-iterations: expected an integer >= 1, found 0" in capsys.readouterr().err


def _start_with(change):
    import dataclasses

    _, start = simulate_bal(n_cameras=5, n_points=40, seed=3, noise_px=0.5)
    data = dataclasses.replace(start, cameras=start.cameras.copy(), points=start.points.copy(),
                               observations=start.observations.copy())
    change(data)
    return data


def _at_camera_centre(data, observation=7):
    """Move the point of one observation onto the centre of its camera (0/0 in the projection)."""
    from frame.bal import pose_from_bal

    camera, point = data.camera_index[observation], data.point_index[observation]
    data.points[point] = pose_from_bal(data.cameras[camera])[0, :3]
    return int(np.flatnonzero(data.point_index == point)[0])


@pytest.mark.parametrize("name", ["observation 1e160", "k1 1e100", "point at a camera centre"])
def test_a_start_without_a_finite_cost_exits_2_naming_the_line(tmp_path, capsys, name):
    """Issue 11, item 11: finite values whose cost is not finite ran 50 iterations and exited 1."""
    first = {}

    def change(data):
        if name == "observation 1e160":
            data.observations[7, 0] = 1e160
            first["obs"] = 7
        elif name == "k1 1e100":
            data.cameras[data.camera_index[3], 7] = 1e100
            first["obs"] = int(np.flatnonzero(data.camera_index == data.camera_index[3])[0])
        else:
            first["obs"] = _at_camera_centre(data)

    data = _start_with(change)
    path = tmp_path / "bad_start.txt"
    write_bal(path, data)
    assert main(["bal", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"bad_start.txt, line {first['obs'] + 2}: camera {data.camera_index[first['obs']]} and point " in err
    assert "the cost would not be finite" in err and "Traceback" not in err


def test_a_start_without_a_finite_cost_is_refused_in_memory_by_observation():
    from frame.bal import build_bal_problem
    from frame.errors import InputError

    data = _start_with(lambda d: d.observations.__setitem__((5, 1), np.inf))
    assert data.path is None
    with pytest.raises(InputError, match="BAL observation 5: camera .* residual or derivative of inf"):
        build_bal_problem(data)
