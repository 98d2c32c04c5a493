"""A staging file cut to fit a device call arrives whole: benchmarks/gpu_restage.py cuts it into
pieces, and the unpack script that every part carries joins them once, and only once, all have
arrived."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from gpu_restage import UNPACK_CACHE, cut_oversize  # noqa: E402


def test_cut_pieces_join_to_the_original_bytes_after_the_last_piece(tmp_path):
    data = np.random.default_rng(0).integers(0, 256, 2500, dtype=np.uint8).tobytes()
    parts = tmp_path / "parts"
    parts.mkdir()
    (parts / "big.whl").write_bytes(data)
    (parts / "small.whl").write_bytes(b"x" * 100)
    cut_oversize(parts, 1000)
    assert sorted(p.name for p in parts.iterdir()) == ["big.whl.cut00of03", "big.whl.cut01of03", "big.whl.cut02of03", "small.whl"]
    assert all(p.stat().st_size <= 1000 for p in parts.iterdir())
    stage = tmp_path / "stage"
    stage.mkdir()
    script = tmp_path / "unpack_cache.sh"
    script.write_text(UNPACK_CACHE)
    env = {**os.environ, "STAGE": str(stage)}
    # One piece per call, the last first: nothing is joined until all three are there.
    for name in ("big.whl.cut02of03", "big.whl.cut00of03"):
        (stage / name).write_bytes((parts / name).read_bytes())
        subprocess.run(["bash", str(script)], env=env, check=True)
        assert not (stage / "big.whl").exists()
    (stage / "big.whl.cut01of03").write_bytes((parts / "big.whl.cut01of03").read_bytes())
    subprocess.run(["bash", str(script)], env=env, check=True)
    assert [p.name for p in stage.iterdir()] == ["big.whl"]
    assert (stage / "big.whl").read_bytes() == data
