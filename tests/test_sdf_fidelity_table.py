"""benchmarks/sdf_fidelity_table.py judges the sdf candidates: rise per turn within 2% of the
pitch, torque to turn within 25% of the helix model's, grasp turns within 10% of the fine mesh's,
and names the fastest candidate at 4096 worlds that passes all three."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HELIX_TORQUE = 2.83e-4


def _record(folder: Path, rise: float, torque: float, turns: float, rate: float) -> Path:
    folder.mkdir(parents=True)
    bench = [{"thread": "sdf", "worlds": w, "policy_steps_per_s": rate, "env_steps_per_s": rate / 2, "peak_device_memory_bytes": 2**30} for w in (256, 1024, 4096)]
    record = {
        "device_name": "NVIDIA H100 80GB HBM3", "date": "2026-12-22",
        "sweeps": [{"thread": "sdf", "rise_per_turn_mm": rise, "torque_to_turn_Nm": torque}],
        "grasps": [{"thread": "sdf", "turns": turns, "turns_per_world": [turns]}],
        "bench": bench,
    }  # fmt: skip
    (folder / "gpu_results.json").write_text(json.dumps(record))
    return folder


def test_each_check_and_the_fastest_candidate_that_passes_them(tmp_path):
    helix = tmp_path / "helix.json"
    helix.write_text(json.dumps({"sweeps": [{"thread": "helix", "torque_to_turn_Nm": HELIX_TORQUE}]}))
    reference = _record(tmp_path / "fine", 1.973, 3.53e-4, 0.95, 3000.0)
    candidates = [
        _record(tmp_path / "passes", 2.035, 3.53e-4, 0.90, 20000.0),  # 1.75% long, 1.247x, 5% fewer turns
        _record(tmp_path / "long-rise", 2.05, 3.53e-4, 0.95, 40000.0),  # 2.5% long
        _record(tmp_path / "stiff", 2.0, 3.6e-4, 0.95, 50000.0),  # 1.27x the helix torque
        _record(tmp_path / "slips", 2.0, 2.83e-4, 0.80, 60000.0),  # 16% fewer turns
        _record(tmp_path / "slower", 2.0, 2.83e-4, 0.95, 10000.0),
    ]
    out = tmp_path / "table.json"
    cmd = [sys.executable, str(ROOT / "benchmarks" / "sdf_fidelity_table.py"), "--helix", str(helix), "--reference", str(reference)]
    cmd += ["--candidates", *map(str, candidates), "--out", str(out), "--markdown", str(tmp_path / "table.md")]
    run = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    verdicts = {r["candidate"]: (r["rise_ok"], r["torque_ok"], r["grasp_ok"]) for r in result["candidates"]}
    assert verdicts == {
        "fine": (True, True, True), "passes": (True, True, True), "long-rise": (False, True, True),
        "stiff": (True, False, True), "slips": (True, True, False), "slower": (True, True, True),
    }  # fmt: skip
    assert result["fastest_keeping_fidelity"] == "passes"
    assert "| slips |" in (tmp_path / "table.md").read_text()


def test_a_folder_without_a_record_is_named(tmp_path):
    helix = tmp_path / "helix.json"
    helix.write_text(json.dumps({"sweeps": [{"thread": "helix", "torque_to_turn_Nm": HELIX_TORQUE}]}))
    cmd = [sys.executable, str(ROOT / "benchmarks" / "sdf_fidelity_table.py"), "--helix", str(helix), "--reference", str(tmp_path / "missing")]
    run = subprocess.run(cmd + ["--candidates", str(tmp_path), "--out", str(tmp_path / "t.json")], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 1 and "missing/gpu_results.json: no gpu_plan.py record" in run.stderr


def test_the_helix_grasp_is_the_reference_where_the_fine_meshs_grasp_could_not_run(tmp_path):
    """As on 2026-12-22: the fine scene's grasp overflowed its contact capacity, so it gives no
    turns; `--grasp-reference helix` judges the candidates' grasps against the helix model's."""
    helix = tmp_path / "helix.json"
    helix.write_text(json.dumps({
        "sweeps": [{"thread": "helix", "torque_to_turn_Nm": HELIX_TORQUE}],
        "grasps": [{"thread": "helix", "turns": 1.0}],
    }))  # fmt: skip
    reference = _record(tmp_path / "fine", 1.871, 3.53e-4, None, 3556.0)
    holds = _record(tmp_path / "holds", 1.987, 3.53e-4, 0.997, 86000.0)  # 0.3% fewer turns than the helix's
    loses = _record(tmp_path / "loses", 1.939, 3.53e-4, 0.620, 90000.0)  # one world of four lost the nut
    cmd = [sys.executable, str(ROOT / "benchmarks" / "sdf_fidelity_table.py"), "--helix", str(helix), "--reference", str(reference)]
    cmd += ["--candidates", str(holds), str(loses), "--markdown", str(tmp_path / "t.md")]
    for grasp_reference, fastest in (("fine", None), ("helix", "holds")):
        out = tmp_path / f"{grasp_reference}.json"
        run = subprocess.run(cmd + ["--out", str(out), "--grasp-reference", grasp_reference], capture_output=True, text=True, cwd=ROOT)
        assert run.returncode == 0, run.stderr
        result = json.loads(out.read_text())
        assert result["grasp_reference"] == grasp_reference and result["fastest_keeping_fidelity"] == fastest
    assert result["reference_grasp_turns"] == 1.0
    assert "helix model's scripted grasp" in (tmp_path / "t.md").read_text()


def test_a_helix_record_without_a_grasp_cannot_be_the_grasp_reference(tmp_path):
    helix = tmp_path / "helix.json"
    helix.write_text(json.dumps({"sweeps": [{"thread": "helix", "torque_to_turn_Nm": HELIX_TORQUE}]}))
    reference = _record(tmp_path / "fine", 1.871, 3.53e-4, None, 3556.0)
    cmd = [sys.executable, str(ROOT / "benchmarks" / "sdf_fidelity_table.py"), "--helix", str(helix), "--reference", str(reference)]
    run = subprocess.run(cmd + ["--candidates", str(reference), "--out", str(tmp_path / "t.json"), "--grasp-reference", "helix"], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 1 and "no helix grasp check with turns" in run.stderr
