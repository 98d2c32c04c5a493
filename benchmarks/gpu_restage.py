"""Re-split ../shared/gpu/prepare.sh's staging parts so that each fits beside our tree in one call.

A device call carries at most 64 MiB: the working tree (tracked and untracked, not ignored) plus
the paths named in `carry`. prepare.sh packs its parts to 46 MiB, which no longer fits beside a
tree of more than 18 MiB. This script pools every file of .gpu-carry/p*/ (and, with --cache, the
Warp kernel cache that benchmarks/cuda_kernel_cache.py packs), cuts warp.so's compressed stream
into pieces that install.py joins again in name order, cuts any other file bigger than a part
into NAME.cutKKofNN pieces that unpack_cache.sh joins once all have arrived, and first-fits all
of it into parts .gpu-carry/s1 .. sN that leave --spare MB of the 64 MiB free beside the tree.
install.py rides in the last part. Then, one call per part, back to back:

    parts s1 .. sN-1:  mkdir -p /tmp/stage && cp .gpu-carry/sK/* /tmp/stage/ && bash .gpu-carry/sK/unpack_cache.sh
    last part sN:      cp .gpu-carry/sN/* /tmp/stage/ && python3 .gpu-carry/sN/install.py && ...

(`unpack_cache.sh` is in every part: it unpacks the kernel cache into /tmp/wcache/1.19.0 if this
part brought it, and does nothing otherwise.)

Run again on its own parts s1 .. sN (no prepare.sh parts left), it cuts them again for the tree
as it is now: the tree grows with every session's results.

Usage: python benchmarks/gpu_restage.py [--cache /tmp/warp_cuda_cache_sm90.tar.xz] [--spare 8]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
from pathlib import Path

CARRY_LIMIT = 64 * 1024 * 1024
"""Bytes one device call carries, tree included."""

CACHE_NAME = "warp_cuda_cache_sm90.tar.xz"
UNPACK_CACHE = f"""#!/usr/bin/env bash
# Unpacks the Warp kernel cache if this part carried it, and joins a file cut into NAME.cutKKofNN
# pieces once all NN have arrived (benchmarks/gpu_restage.py). STAGE is for the test.
stage="${{STAGE:-/tmp/stage}}"
if [ -f "$stage/{CACHE_NAME}" ]; then
  mkdir -p /tmp/wcache/1.19.0 && tar xJf "$stage/{CACHE_NAME}" -C /tmp/wcache/1.19.0 && rm "$stage/{CACHE_NAME}"
fi
for first in "$stage"/*.cut00of*; do
  [ -e "$first" ] || continue
  base="${{first%.cut00of*}}"; n="${{first##*of}}"
  if [ "$(ls "$base".cut*of"$n" | wc -l)" -eq "$((10#$n))" ]; then
    cat $(ls "$base".cut*of"$n" | sort) > "$base" && rm "$base".cut*of"$n"
  fi
done
"""


CUT_PIECE = re.compile(r"(?P<base>.+)\.cut(?P<k>\d{2})of(?P<n>\d{2})")
"""A piece's name; two digits each, so that the shell's name order is the piece order."""


def piece_count(size: int, limit: int) -> int:
    return -(-size // limit)


def cut_oversize(folder: Path, limit: int) -> None:
    """Replace every file in folder bigger than limit bytes by pieces NAME.cutKKofNN of at most
    limit bytes each (at most 99: main checks before anything moves), which UNPACK_CACHE joins
    again in name order."""
    for f in [f for f in folder.iterdir() if f.stat().st_size > limit]:
        data = f.read_bytes()
        count = piece_count(len(data), limit)
        for k in range(count):
            (folder / f"{f.name}.cut{k:02d}of{count:02d}").write_bytes(data[k * limit : (k + 1) * limit])
        f.unlink()


def tree_bytes(root: Path) -> int:
    """What the device tool copies of the working tree: tracked files and untracked, unignored ones."""
    names = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=root, capture_output=True, check=True).stdout
    # The larger of the bytes and the blocks on disk: the tool refused a carry whose bytes fitted.
    stats = [(root / n).stat() for n in names.decode().split("\0") if n and (root / n).is_file()]
    return sum(max(st.st_size, st.st_blocks * 512) for st in stats)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--carry", type=Path, default=Path(".gpu-carry"), help="prepare.sh's output folder")
    ap.add_argument("--cache", type=Path, default=None, help="the kernel cache archive to carry too")
    ap.add_argument("--spare", type=float, default=8.0, help="MB to leave free in every call")
    args = ap.parse_args()
    root = Path(subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True).stdout.strip())
    carry = root / args.carry if not args.carry.is_absolute() else args.carry
    # prepare.sh's parts p1 .., or this script's own s1 .. to cut again when the tree has grown.
    made = "p" if any(carry.glob("p[0-9]*")) else "s"
    sources = sorted(p for p in carry.glob(f"{made}[0-9]*/*") if p.name != "unpack_cache.sh")
    if not sources:
        raise SystemExit(f"no staging parts under {carry}: run `bash ../shared/gpu/prepare.sh` first")
    tree = tree_bytes(root)
    limit = CARRY_LIMIT - tree - int(args.spare * 1e6)
    if limit < 8e6:
        raise SystemExit(f"the tree is {tree / 1e6:.1f} MB: too little of the 64 MiB is left for parts; make the tree smaller")
    # Whole files, pieces of an earlier cut counted as the file they join to. Checked before
    # anything moves: a refusal leaves the parts as they were.
    whole: dict[str, int] = {CACHE_NAME: args.cache.stat().st_size} if args.cache is not None else {}
    for p in sources:
        cut = CUT_PIECE.fullmatch(p.name)
        if cut is not None:
            whole[cut["base"]] = whole.get(cut["base"], 0) + p.stat().st_size
        elif not p.name.startswith("warpso.part"):
            whole[p.name] = p.stat().st_size
    largest = max(whole, key=whole.get)
    if piece_count(whole[largest], limit) > 99:
        raise SystemExit(f"{largest} would be cut into more than 99 pieces of {limit / 1e6:.1f} MB: pass a smaller --spare")
    pool = carry / "_pool"
    shutil.rmtree(pool, ignore_errors=True)
    pool.mkdir()
    # warp.so's compressed stream, joined and cut again; install.py reads warpso.part* in name order.
    stream = b"".join(p.read_bytes() for p in sorted(carry.glob(f"{made}[0-9]*/warpso.part*"), key=lambda p: p.name))
    piece = limit // 2
    for k in range(0, len(stream), piece):
        (pool / f"warpso.part{k // piece:02d}").write_bytes(stream[k : k + piece])
    # Pieces of an earlier cut are joined again (in piece order), then every file over a part's
    # size is cut anew.
    for p in sorted(sources, key=lambda q: q.name):
        cut = CUT_PIECE.fullmatch(p.name)
        if cut is not None:
            with open(pool / cut["base"], "ab") as joined:
                joined.write(p.read_bytes())
        elif not p.name.startswith("warpso.part"):
            shutil.move(str(p), pool / p.name)
    if args.cache is not None:
        shutil.copy(args.cache, pool / CACHE_NAME)
    cut_oversize(pool, limit)
    for old in list(carry.glob("p[0-9]*")) + list(carry.glob("s[0-9]*")):
        shutil.rmtree(old)
    files = sorted((p for p in pool.iterdir() if p.name != "install.py"), key=lambda p: -p.stat().st_size)
    parts: list[list[Path]] = []
    sizes: list[int] = []
    for f in files:
        s = f.stat().st_size
        for i, used in enumerate(sizes):
            if used + s <= limit:
                parts[i].append(f)
                sizes[i] += s
                break
        else:
            parts.append([f])
            sizes.append(s)
    smallest = sizes.index(min(sizes))
    parts.append(parts.pop(smallest))  # the smallest last: it travels with the experiment
    parts[-1].append(pool / "install.py")
    for i, members in enumerate(parts, 1):
        d = carry / f"s{i}"
        d.mkdir()
        for f in members:
            shutil.move(str(f), d / f.name)
        (d / "unpack_cache.sh").write_text(UNPACK_CACHE)
        print(f"s{i}: {sum(f.stat().st_size for f in d.iterdir()) / 1e6:.1f} MB: {', '.join(sorted(f.name for f in d.iterdir()))}")
    pool.rmdir()
    print(f"tree {tree / 1e6:.1f} MB; each part at most {limit / 1e6:.1f} MB; carry .gpu-carry/s1 .. s{len(parts)} in consecutive calls")


if __name__ == "__main__":
    main()
