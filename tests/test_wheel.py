"""The package as a user installs it: `python -m build` makes an sdist and a wheel, and the wheel,
installed into a fresh virtual environment outside the checkout, runs the demo and a one-iteration
training run (its kernels, assets and viewer sub-packages come from the wheel, not the tree)."""

import json
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).parents[1]


def _run(args: list, cwd: Path, timeout: int = 900) -> str:
    done = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{args}: {done.stderr[-2000:]}"
    return done.stdout


def test_the_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "build", "--sdist", "--wheel", "--outdir", str(dist), str(ROOT)], cwd=tmp_path)
    wheels, sdists = list(dist.glob("*.whl")), list(dist.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1
    names = zipfile.ZipFile(wheels[0]).namelist()
    for module in ("kernels/helix.py", "assets/hand_e.py", "viewer/app.py", "learners/ppo/trainer.py", "sim/thread_models/sdf.py", "io/policy_export.py", "cli/main.py", "tasks/unscrew.py"):
        assert f"warp_nutbolt/{module}" in names, module

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], cwd=tmp_path)
    python = venv / "bin" / "python"
    # torch first, the CPU build this machine keeps (an unpinned torch would pull a CUDA build).
    _run([str(python), "-m", "pip", "install", "-q", "torch==2.13.0"], cwd=tmp_path)
    _run([str(python), "-m", "pip", "install", "-q", str(wheels[0])], cwd=tmp_path)
    cli = str(venv / "bin" / "warp-nutbolt")
    where = _run([str(python), "-c", "import warp_nutbolt.kernels.helix as m; print(m.__file__)"], cwd=tmp_path)
    assert str(venv) in where and str(ROOT) not in where

    demo = json.loads(_run([cli, "demo", "--device", "cpu", "--worlds", "1"], cwd=tmp_path).strip().splitlines()[-1])
    assert abs(demo["rise_per_turn_mm"] - 2.0) < 0.05
    out = tmp_path / "run"
    train = [cli, "train", "--preset", "quick-cpu", "--iterations", "1", "--worlds", "2", "--no-progress", "--out", str(out)]
    result = json.loads(_run(train, cwd=tmp_path).strip().splitlines()[-1])
    assert result["iteration"] == 1 and (out / "checkpoints" / "latest.pt").is_file()
