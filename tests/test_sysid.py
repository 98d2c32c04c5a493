"""System identification: the swarm recovers known parameters; Newton's gradients are right but
serve a different model; bad logs are refused naming the row; a swarm cut off midway has
reported its best so far."""

import json

import numpy as np
import pytest

from warp_nutbolt.cli.main import main
from warp_nutbolt.sysid.log import COLUMNS, LogError, read_log
from warp_nutbolt.sysid.run import load_identified


def test_swarm_recovers_the_stiffness(tmp_path):
    """Synthetic log from stiffness 0.7x and 1.4x nominal; the swarm starts at nominal (and at
    random points) and must land within 3% of both."""
    out = tmp_path / "sid"
    assert main(["sysid", "--synthetic", "--params", "stiffness", "--particles", "12", "--iterations", "10", "--seconds", "1.5", "--out", str(out)]) == 0
    result = json.loads((out / "identified.json").read_text())
    for name, err in result["relative_error"].items():
        assert abs(err) < 0.03, (name, err)
    history = json.loads((out / "cost_history.json").read_text())["pso"]
    assert history[-1] < 0.01 * result["nominal_cost"] and all(b <= a for a, b in zip(history, history[1:]))
    progress = json.loads((out / "progress.json").read_text())  # the last iteration's best, as a cut-off run would leave it
    assert progress["iterations_done"] == progress["iterations"] == 10 == len(history) - 1
    assert progress["cost"] == history[-1] and progress["values"] == result["runs"]["pso"]["values"]
    robot, gripper = load_identified(out / "identified.json")
    assert robot.stiffness == pytest.approx((result["identified"]["stiffness_j1-3"], result["identified"]["stiffness_j4-6"]))
    assert (out / "fig2.png").stat().st_size > 10_000
    log = read_log(out / "synthetic_log.npz")
    assert log.q.shape == (181, 6)


def test_newton_gradients_are_right_but_model_a_different_arm():
    """Featherstone + wp.Tape gives the position loss's true gradient (central differences), but the
    true parameters are not a minimum of its loss on a MuJoCo-made log (one step down the gradient
    from the truth lowers it): gradient descent there identifies Featherstone's arm, not ours."""
    from warp_nutbolt.sysid.arm_batch import ArmBatch
    from warp_nutbolt.sysid.gradient import FeatherstoneArm
    from warp_nutbolt.sysid.params import ParamSpace
    from warp_nutbolt.sysid.synthetic import synthetic_log

    log, truth = synthetic_log(["stiffness"], seconds=0.3)
    space = ParamSpace(["stiffness"])
    arm = FeatherstoneArm()
    x = np.array([0.1, -0.1])
    loss, grad = arm.cost_and_gradient(log, x)
    h = 0.02
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        fd = (arm.cost_and_gradient(log, x + e)[0] - arm.cost_and_gradient(log, x - e)[0]) / (2 * h)
        assert grad[i] == pytest.approx(fd, rel=0.1, abs=1e-9), i
    x_truth = space.coords([truth[n] for n in space.names])
    batch = ArmBatch(1)
    batch.set_particles([space.full(x_truth)])
    q, _ = batch.rollout(log)
    assert float(((q[0] - log.q) ** 2).mean()) < 1e-12  # in MuJoCo the truth is the exact minimum
    at_truth, g = arm.cost_and_gradient(log, x_truth)
    stepped, _ = arm.cost_and_gradient(log, x_truth - 0.05 * g / np.linalg.norm(g))
    assert stepped < 0.97 * at_truth, (stepped, at_truth)  # in Featherstone it is not a minimum at all


def write(path, rows):
    path.write_text(",".join(COLUMNS) + "\n" + "\n".join(",".join(str(x) for x in r) for r in rows) + "\n")


def test_bad_logs_are_refused_naming_the_row(tmp_path, capsys):
    good = np.zeros((20, 19))
    good[:, 0] = np.arange(20) * 0.01
    cases = {
        "nan": (lambda d: d.__setitem__((12, 8), np.nan), "non-finite value in row 12, column q2"),
        "back": (lambda d: d.__setitem__((7, 0), 0.0), "time does not increase at row 7"),
        "uneven": (lambda d: d.__setitem__((slice(15, None), 0), d[15:, 0] + 0.005), "the time step changes at row 15"),
    }
    for name, (damage, message) in cases.items():
        data = good.copy()
        damage(data)
        write(tmp_path / f"{name}.csv", data)
        with pytest.raises(LogError, match=message):
            read_log(tmp_path / f"{name}.csv")
        with pytest.raises(SystemExit) as info:
            main(["sysid", "--data", str(tmp_path / f"{name}.csv"), "--params", "stiffness", "--out", str(tmp_path / "o")])
        assert info.value.code == 2
        assert message in capsys.readouterr().err
    (tmp_path / "cols.csv").write_text("time,q1\n0,1\n")
    with pytest.raises(LogError, match="header"):
        read_log(tmp_path / "cols.csv")
    with pytest.raises(SystemExit) as info:
        main(["sysid", "--synthetic", "--params", "stiffness,colour", "--out", str(tmp_path / "o")])
    assert info.value.code == 2 and "allowed groups are stiffness, friction, masses" in capsys.readouterr().err


def test_a_swarm_cut_off_midway_has_reported_its_best_so_far():
    """The progress callback after iteration k holds the lowest cost of every evaluation so
    far (NumPy quadratic; the cost raises on the 5th call, as a killed run stops)."""
    from warp_nutbolt.sysid.pso import particle_swarm

    seen, reports = [], []

    def cost(x):
        if len(seen) == 4:
            raise KeyboardInterrupt
        c = ((x - 0.3) ** 2).sum(axis=1)
        seen.append(c)
        return c

    with pytest.raises(KeyboardInterrupt):
        particle_swarm(cost, dim=3, bound=1.0, particles=8, iterations=10, on_iteration=lambda r: reports.append(dict(r)))
    assert [r["iterations"] for r in reports] == [0, 1, 2, 3]
    assert reports[-1]["cost"] == float(np.concatenate(seen).min())
    assert ((reports[-1]["x"] - 0.3) ** 2).sum() == pytest.approx(reports[-1]["cost"])


def test_levenberg_marquardt_solves_a_linear_least_squares_problem():
    """Residuals A x - b (NumPy): the solution is np.linalg.lstsq's, reached in a few iterations,
    each evaluating 2D + 1 points in one batch; a start outside the bounds is clipped in."""
    from warp_nutbolt.sysid.levenberg_marquardt import levenberg_marquardt

    rng = np.random.default_rng(0)
    A = rng.standard_normal((40, 4)) * np.array([1.0, 0.1, 0.01, 3.0])  # columns of very different scales
    b = rng.standard_normal(40)
    calls = []

    def residuals(X):
        calls.append(len(X))
        return X @ A.T - b

    out = levenberg_marquardt(residuals, np.full(4, 5.0), bound=1e3, worlds=9, iterations=20)
    np.testing.assert_allclose(out["x"], np.linalg.lstsq(A, b, rcond=None)[0], rtol=1e-6)
    assert set(calls) == {9} and out["iterations"] < 20
    assert all(b_ <= a_ for a_, b_ in zip(out["history"], out["history"][1:]))
    with pytest.raises(ValueError, match="needs 9 worlds"):
        levenberg_marquardt(residuals, np.zeros(4), bound=1.0, worlds=8, iterations=1)


def rtde_recording(path, log, duplicate=(), skip=(), period=0.002, extra=True):
    """A CSV as ur_rtde's startFileRecording writes it: timestamp, then each variable's elements
    as name_0..name_5, our log's samples on the controller clock."""
    names = ["timestamp"] + [f"{v}_{j}" for v in ("target_q", "target_qd", "actual_q", "actual_qd") for j in range(6)] + (["robot_mode"] if extra else [])
    lines = [",".join(names)]
    for k in range(len(log.time)):
        if k in skip:
            continue
        row = [1234.5 + k * period, *log.target[k], *np.zeros(6), *log.q[k], *log.qd[k]] + ([7] if extra else [])
        for _ in range(2 if k in duplicate else 1):
            lines.append(",".join(f"{x:.6f}" for x in row))
    path.write_text("\n".join(lines) + "\n")


def test_a_ur_rtde_recording_reads_as_a_log(tmp_path):
    from warp_nutbolt.sysid.log import JointLog

    t = np.arange(50) * 0.002
    log = JointLog(time=t, target=np.sin(t)[:, None] * np.arange(1, 7), q=np.cos(t)[:, None] * np.arange(1, 7), qd=-np.sin(t)[:, None] * np.arange(1, 7))
    rtde_recording(tmp_path / "r.csv", log, duplicate={3, 10}, skip={20})
    got = read_log(tmp_path / "r.csv")
    np.testing.assert_allclose(got.time, t, atol=1e-9)  # from the first timestamp, one row per period
    for a, b in ((got.target, log.target), (got.q, log.q), (got.qd, log.qd)):
        np.testing.assert_allclose(a, b, atol=2e-5)  # six decimals as ur_rtde writes them; row 20 interpolated
    # Damaged recordings are refused, naming the line (1-based, header = line 1) and the column.
    text = (tmp_path / "r.csv").read_text().splitlines()
    cases = {
        "word": (5, lambda f: f.__setitem__(14, "nan?"), "line 6, column actual_q_1"),
        "short": (9, lambda f: f.pop(), "line 10 has 25 values; the header names 26"),
        "odd": (30, lambda f: f.__setitem__(0, f"{float(f[0]) + 0.0007:.6f}"), "not a whole number of controller periods"),
    }
    for name, (row, damage, message) in cases.items():
        lines = list(text)
        fields = lines[row].split(",")
        damage(fields)
        lines[row] = ",".join(fields)
        (tmp_path / f"{name}.csv").write_text("\n".join(lines) + "\n")
        with pytest.raises(LogError, match=message):
            read_log(tmp_path / f"{name}.csv")
    (tmp_path / "cols.csv").write_text("timestamp,actual_q_0\n0,1\n")
    with pytest.raises(LogError, match="needs target_q_0"):
        read_log(tmp_path / "cols.csv")
