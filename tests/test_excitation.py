"""The excitation trajectory: a checked file that play-ur can stream, clear of the table and the
bolt, at rest at both ends, and better conditioned than the three sines it replaces; on a
synthetic log of it the swarm and Levenberg-Marquardt recover every group; misuse exits 2."""

import json

import numpy as np
import pytest

from warp_nutbolt.assets.ur5e import link_frames
from warp_nutbolt.cli.main import main
from warp_nutbolt.config.sim import SimConfig
from warp_nutbolt.hardware.check import read_trajectory_csv
from warp_nutbolt.hardware.limits import UR5E
from warp_nutbolt.sysid import excitation as design


@pytest.fixture(scope="module")
def excitation_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("excitation") / "t.csv"
    assert main(["excitation", "--out", str(out), "--generations", "2", "--population", "4"]) == 0  # 12 s
    return out


def test_the_excitation_passes_its_check_and_is_better_conditioned(excitation_file, capsys):
    assert main(["check-trajectory", str(excitation_file)]) == 0
    meta = json.loads(excitation_file.with_suffix(".json").read_text())
    ident = meta["identifiability"]
    assert ident["after"]["condition_number"] < 0.7 * ident["before"]["condition_number"]  # the design's criterion
    assert set(ident["after"]["sensitivity"]) == set(ident["parameters"]) and len(ident["parameters"]) == 11
    assert meta["limits"]["acceleration"] == UR5E.acceleration and meta["rate_hz"] == 500.0
    assert main(["play-ur", str(excitation_file), "--host", "192.0.2.1", "--record", "log.csv"]) == 0  # a dry run: nothing moves
    assert "startFileRecording" in capsys.readouterr().err


def test_the_excitation_starts_and_ends_at_rest_clear_of_the_table_and_the_bolt(excitation_file):
    data = read_trajectory_csv(excitation_file)
    q, dt = data[:, 1:7], data[1, 0] - data[0, 0]
    centre = np.asarray(json.loads(excitation_file.with_suffix(".json").read_text())["design"]["centre"])
    np.testing.assert_allclose(q[0], centre, atol=1e-12)
    np.testing.assert_allclose(q[-1], centre, atol=1e-9)
    assert np.abs(q[1] - q[0]).max() / dt < 1e-4 and np.abs(q[-1] - q[-2]).max() / dt < 1e-4  # rad/s: the quintic ramp starts as t^3
    assert (np.abs(q - centre) <= np.asarray(design.EXCURSION) + 1e-9).all()
    cfg = SimConfig()
    bolt, bolt_top = cfg.scene.bolt_position, cfg.scene.bolt_position[2] + cfg.nut_bolt.thread_top
    for row in q[::25]:  # every 50 ms, through the DH chain independently of the design's own check
        frames = link_frames(cfg.robot, row)
        tcp = frames[-1][:3, 3] + cfg.gripper.tcp_offset * frames[-1][:3, 2]
        assert tcp[2] >= design.TABLE_CLEARANCE and min(f[2, 3] for f in frames[1:]) >= design.TABLE_CLEARANCE
        near_bolt = np.hypot(tcp[0] - bolt[0], tcp[1] - bolt[1]) < design.BOLT_CLEARANCE
        assert not near_bolt or tcp[2] >= bolt_top + design.BOLT_CLEARANCE


def test_fit_to_limits_brings_every_joint_to_its_tightest_bound():
    """Each joint's scale puts its tightest bound (excursion, speed, acceleration, jerk, by the
    check's finite differences) exactly at the limit, times one common 0.9^k where the clearance
    shrank the whole trajectory."""
    rng = np.random.default_rng(3)
    coefficients = rng.standard_normal((6, design.HARMONICS, 2)) / np.arange(1, design.HARMONICS + 1)[None, :, None]
    seconds, rate = 8.0, 500.0
    scale = design.fit_to_limits(coefficients, seconds, rate, UR5E, np.asarray(design.CENTRE), SimConfig())
    assert scale is not None
    x = design._series(coefficients, design.sample_times(seconds, rate), seconds)
    used = [np.abs(x).max(0) * scale / np.asarray(design.EXCURSION)]
    for order, bound in ((1, UR5E.velocity), (2, UR5E.acceleration), (3, UR5E.jerk)):
        used.append(np.abs(np.diff(x, n=order, axis=0)).max(0) * rate**order * scale / (0.98 * bound))
    tightest = np.max(used, axis=0)  # 0.9^k for every joint
    k = np.log(tightest) / np.log(0.9)
    np.testing.assert_allclose(k, np.round(k[0]), atol=1e-9)


def test_conditioning_names_collinear_parameters_and_the_weakest_direction():
    """Columns b and c move the log alike (c = 2 b + a little): each is the other's partner with
    |cos| near 1, a is orthogonal to both, and the weakest direction is b against c."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal(200), rng.standard_normal(200)
    a -= b * (a @ b) / (b @ b)  # a orthogonal to b
    c = 2.0 * b + 1e-3 * a
    report = design.conditioning(np.stack([a, b, c], axis=1), ["a", "b", "c"])
    col = report["collinearity"]
    assert col["b"]["with"] == "c" and col["c"]["with"] == "b" and col["b"]["abs_cos"] > 0.999999
    assert col["a"]["abs_cos"] < 1e-3
    weak = report["weakest_direction"]
    # The near-null direction of [b, c] is (2, -1) / sqrt(5): a change of c undone by twice as much b.
    np.testing.assert_allclose([abs(weak["b"]), abs(weak["c"])], [2 / np.sqrt(5), 1 / np.sqrt(5)], atol=1e-3)
    assert weak["b"] * weak["c"] < 0 and abs(weak["a"]) < 1e-3


def test_excitation_misuse_exits_2(tmp_path, capsys):
    for args, message in (
        (["--seconds", "1"], "at least 3 s"),
        (["--velocity", "10"], "at most the UR5e's 3.14159"),
        (["--rate", "0"], "positive rate"),
    ):
        with pytest.raises(SystemExit) as info:
            main(["excitation", "--out", str(tmp_path / "t.csv"), *args])
        assert info.value.code == 2 and message in capsys.readouterr().err
        assert not (tmp_path / "t.csv").exists()
    with pytest.raises(SystemExit) as info:
        main(["sysid", "--data", str(tmp_path / "none.csv"), "--excitation", str(tmp_path / "t.csv"), "--out", str(tmp_path / "o")])
    assert info.value.code == 2


def test_identification_on_the_excitation_recovers_stiffness_friction_and_the_big_masses(excitation_file, tmp_path):
    """All 11 parameters at once, each off nominal (sysid.synthetic.TRUE_FACTORS), from a log of
    the designed trajectory: a 23-particle swarm, then Levenberg-Marquardt. Stiffness within 1%,
    friction within 5%, the gripper and links 2 and 3 within 10%. Link 1, the second heaviest, is
    not identifiable from joint signals: its centre of mass is on the vertical joint-1 axis, so it
    acts only as a small constant inertia beside joint 1's rotor inertia, and it has the smallest
    sensitivity of all the parameters (docs/sysid.md)."""
    out = tmp_path / "sid"
    args = ["sysid", "--synthetic", "--excitation", str(excitation_file), "--particles", "23", "--iterations", "5", "--lm-iterations", "12", "--out", str(out)]
    assert main(args) == 0
    result = json.loads((out / "identified.json").read_text())
    err = result["relative_error"]
    assert set(result["runs"]) == {"pso", "lm", "lm_from_nominal"}
    assert result["runs"][result["best_method"]]["cost"] < 1e-5 * result["nominal_cost"]
    for name in ("stiffness_j1-3", "stiffness_j4-6"):
        assert abs(err[name]) < 0.01, (name, err[name])
    for name in ("friction_j1-3", "friction_j4-6"):
        assert abs(err[name]) < 0.05, (name, err[name])
    for name in ("mass_gripper", "mass_link2", "mass_link3"):
        assert abs(err[name]) < 0.10, (name, err[name])
    sensitivity = json.loads(excitation_file.with_suffix(".json").read_text())["identifiability"]["after"]["sensitivity"]
    assert min(sensitivity, key=sensitivity.get) == "mass_link1"
