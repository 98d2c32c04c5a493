"""Build Warp's CUDA kernel cache on a machine without a GPU, to carry to a device machine.

A fresh GPU machine spends minutes compiling Warp modules (Newton's, MuJoCo-Warp's, ours) on
first use, out of a short lease. Warp's NVRTC compiles for a named architecture without a GPU,
and a cached binary is found by the module's content hash, which does not depend on the device.
So: run small CPU versions of the GPU plan's workloads in this process (that loads every module
they use, with the overloads they instantiate), then compile each loaded module for the given
architectures into a fresh cache directory and pack it. On the device machine, unpack it into
Warp's kernel cache; a module whose CUDA path differs (a CUDA-only kernel, a different overload)
misses and compiles there as before, so a stale cache costs time, never correctness.

Usage: python benchmarks/cuda_kernel_cache.py --out cache.tar.xz [--arch 90]
"""

from __future__ import annotations

import argparse
import lzma
import tarfile
import tempfile
import time
from pathlib import Path

import warp as wp


def workloads() -> list[list[str]]:
    """CLI runs that load what benchmarks/gpu_experiment.py's steps load: train (whose env eval
    also builds) with and without the learnable-gpu preset, DAgger, bench and sysid."""
    out = tempfile.mkdtemp()
    return [
        ["train", "--variant", "rt-ir", "--device", "cpu", "--worlds", "2", "--iterations", "1", "--out", f"{out}/run", "--no-progress"],
        # the train-fine steps: the expert's state bank and its curriculum resets load more modules
        ["train", "--preset", "learnable-gpu", "--device", "cpu", "--worlds", "2", "--iterations", "1", "--out", f"{out}/fine", "--no-progress", "--set", "curriculum.expert_episodes=1"],
        # the DAgger steps: the expert acting on the paper's start, the play env beside the learner's
        ["train", "--variant", "rt-ir", "--device", "cpu", "--worlds", "2", "--iterations", "0", "--dagger", "1", "--dagger-worlds", "2", "--out", f"{out}/dagger", "--no-progress"],
        ["bench", "--device", "cpu", "--worlds", "2", "--thread", "helix", "--steps", "2", "--out", f"{out}/bench.json"],
        ["sysid", "--synthetic", "--particles", "2", "--iterations", "1", "--seconds", "0.5", "--device", "cpu", "--out", f"{out}/sysid"],
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True, help="the .tar.xz to write")
    ap.add_argument("--arch", type=int, nargs="+", default=[90], help="CUDA architectures (H100 and H200 are 90)")
    args = ap.parse_args()
    from warp_nutbolt.cli import main as cli

    for argv in workloads():
        print("running", " ".join(argv), flush=True)
        rc = cli(argv)
        if rc not in (0, None):
            raise SystemExit(f"workload {argv[0]} failed with {rc}")
    from warp._src.context import user_modules

    loaded = [m for m in user_modules.values() if m.execs]
    cache = Path(tempfile.mkdtemp())
    start, failed = time.perf_counter(), []
    for i, module in enumerate(loaded):
        try:
            wp.compile_aot_module(module, arch=args.arch, module_dir=cache / module.get_module_identifier(), use_ptx=False)
        except Exception as e:  # noqa: BLE001 - a module that will not build here builds on the GPU
            failed.append(f"{module.name}: {e}")
        print(f"[{i + 1}/{len(loaded)}] {module.name} {time.perf_counter() - start:.0f} s", flush=True)
    tmp = args.out.with_suffix(".partial")
    with lzma.open(tmp, "wb", preset=9) as xz, tarfile.open(fileobj=xz, mode="w") as tar:
        for p in sorted(cache.rglob("*")):
            if p.is_file() and p.suffix in (".cubin", ".meta", ".cu"):  # a load reads the binary and metadata, and notes the source
                tar.add(p, arcname=str(p.relative_to(cache)))
    tmp.replace(args.out)
    print(f"{len(loaded) - len(failed)} of {len(loaded)} modules compiled for sm_{'/'.join(map(str, args.arch))}; {args.out} {args.out.stat().st_size / 2**20:.1f} MiB")
    for f in failed:
        print("not compiled:", f)


if __name__ == "__main__":
    main()
