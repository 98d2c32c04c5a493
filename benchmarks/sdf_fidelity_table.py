"""The sdf fidelity table: each sdf candidate's torque sweep, grasp check and rates
(`gpu_plan.py` records, one folder per candidate) judged against the helix model and the fine
sdf scene, and the fastest candidate that keeps fidelity.

The checks (docs/performance.md, "The sdf thread's defaults"):
- rise per turn within 2% of the pitch (the sweep's median over the worlds that turned >= half a turn);
- torque to start the nut turning within 25% of the helix model's (one step of the sweep's
  log-spaced torque grid, whose ratio is 1.25);
- a nut grasped by the pads turns as with the fine mesh: the scripted grasp cycles' mean turns
  within 10% of the fine reference's, which must itself turn the nut. Where the fine mesh's own
  grasp cannot run (its contacts overflowing the capacity, as on 2026-12-22), `--grasp-reference
  helix` judges the grasp against the helix model's scripted grasp instead, and says so.

Usage: python benchmarks/sdf_fidelity_table.py --helix HELIX.json --reference DIR --candidates DIR... --out OUT.json
       [--markdown OUT.md] [--grasp-reference fine|helix]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from warp_nutbolt.io.atomic_write import write_json_atomic, write_text_atomic

PITCH_MM = 2.0
RISE_TOLERANCE = 0.02
TORQUE_TOLERANCE = 0.25
GRASP_TOLERANCE = 0.10
MIN_REFERENCE_TURNS = 0.1
"""Below this many turns the fine mesh's grasp did not turn the nut, and nothing can match it."""


def _load(folder: Path) -> dict:
    path = folder / "gpu_results.json"
    if not path.is_file():
        raise SystemExit(f"{path}: no gpu_plan.py record there; give the folder gpu_plan.py --out wrote")
    return json.loads(path.read_text())


def _sdf(records: list[dict]) -> dict | None:
    return next((r for r in records if r.get("thread") == "sdf"), None)


def judge(name: str, record: dict, helix_torque: float, reference_turns: float | None) -> dict:
    sweep, grasp = _sdf(record["sweeps"]) or {}, _sdf(record.get("grasps", [])) or {}
    rise, torque, turns = sweep.get("rise_per_turn_mm"), sweep.get("torque_to_turn_Nm"), grasp.get("turns")
    rise_ok = rise is not None and abs(rise - PITCH_MM) / PITCH_MM <= RISE_TOLERANCE
    torque_ok = torque is not None and abs(torque / helix_torque - 1.0) <= TORQUE_TOLERANCE + 1e-9
    grasp_ok = turns is not None and reference_turns is not None and reference_turns >= MIN_REFERENCE_TURNS
    grasp_ok = grasp_ok and abs(turns - reference_turns) <= GRASP_TOLERANCE * reference_turns
    bench = {r["worlds"]: r for r in record["bench"] if r.get("thread") == "sdf"}
    errors = [r.get("error") for r in (sweep, grasp, *bench.values()) if r.get("error")]
    settings = next(iter(bench.values()), sweep)
    return {
        "candidate": name,
        "settings": {k: settings.get(k) for k in ("thread_mesh", "segments_per_turn", "sdf_max_resolution", "contact_gap", "collide_every", "contact_model")},
        "rise_per_turn_mm": rise,
        "rise_ok": rise_ok,
        "torque_to_turn_Nm": torque,
        "torque_over_helix": torque / helix_torque if torque is not None else None,
        "torque_ok": torque_ok,
        "grasp_turns": turns,
        "grasp_turns_per_world": grasp.get("turns_per_world"),
        "grasp_ok": grasp_ok,
        "fidelity_ok": rise_ok and torque_ok and grasp_ok and not errors,
        "policy_steps_per_s": {w: r.get("policy_steps_per_s") for w, r in sorted(bench.items())},
        "env_steps_per_s": {w: r.get("env_steps_per_s") for w, r in sorted(bench.items())},
        "peak_device_memory_MiB": {w: _mib(r.get("peak_device_memory_bytes")) for w, r in sorted(bench.items())},
        "errors": errors,
    }


def _mib(nbytes: int | None) -> float | None:
    return None if nbytes is None else nbytes / 2**20


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def markdown(rows: list[dict], device: str, date: str, grasp_reference: str) -> str:
    lines = [
        f"sdf candidates on {device}, {date}: fidelity against the helix model (rise, torque) and the {grasp_reference} (grasp), "
        "rates from `warp-nutbolt bench`'s run_bench",
        "",
        "| candidate | rise/turn mm | torque / helix | grasp turns | fidelity | physics policy steps/s 256 / 1024 / 4096 | `env.step` 4096 | peak MiB 4096 |",
        "|---|---:|---:|---:|:---:|---:|---:|---:|",
    ]
    for r in rows:
        rates = " / ".join(_fmt(r["policy_steps_per_s"].get(w), ",.0f") for w in (256, 1024, 4096))
        failed = [k for k in ("rise", "torque", "grasp") if not r[f"{k}_ok"]] + (["errors"] if r["errors"] else [])
        verdict = "yes" if r["fidelity_ok"] else "no (" + ", ".join(failed) + ")"
        lines.append(
            f"| {r['candidate']} | {_fmt(r['rise_per_turn_mm'], '.3f')} | {_fmt(r['torque_over_helix'], '.2f')} | {_fmt(r['grasp_turns'], '.3f')} | {verdict} "
            f"| {rates} | {_fmt(r['env_steps_per_s'].get(4096), ',.0f')} | {_fmt(r['peak_device_memory_MiB'].get(4096), ',.0f')} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--helix", type=Path, required=True, help="a gpu_plan.py record with the helix sweep")
    ap.add_argument("--reference", type=Path, required=True, help="the fine sdf scene's gpu_plan.py folder")
    ap.add_argument("--candidates", type=Path, nargs="+", required=True, help="candidate folders, each named after its candidate")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--markdown", type=Path, default=None)
    ap.add_argument("--grasp-reference", choices=("fine", "helix"), default="fine", help="whose scripted grasp the candidates' grasps must match (default: the fine sdf scene's)")
    args = ap.parse_args()
    helix_record = json.loads(args.helix.read_text())
    helix = next((s for s in helix_record["sweeps"] if s.get("thread") == "helix"), None)
    if helix is None or helix.get("torque_to_turn_Nm") is None:
        raise SystemExit(f"{args.helix}: no helix sweep with a torque to turn")
    reference = _load(args.reference)
    if args.grasp_reference == "helix":
        reference_grasp = next((g for g in helix_record.get("grasps", []) if g.get("thread") == "helix" and g.get("turns") is not None), None)
        if reference_grasp is None:
            raise SystemExit(f"{args.helix}: no helix grasp check with turns; run gpu_plan.py --threads helix with --grasp-worlds > 0")
        grasp_reference = "helix model's scripted grasp"
    else:
        reference_grasp = _sdf(reference.get("grasps", [])) or {}
        grasp_reference = "fine sdf scene's scripted grasp"
    rows = [judge(args.reference.name, reference, helix["torque_to_turn_Nm"], reference_grasp.get("turns"))]
    rows += [judge(folder.name, _load(folder), helix["torque_to_turn_Nm"], reference_grasp.get("turns")) for folder in args.candidates]
    passing = [r for r in rows if r["fidelity_ok"] and r["policy_steps_per_s"].get(4096)]
    fastest = max(passing, key=lambda r: r["policy_steps_per_s"][4096], default=None)
    result = {
        "device_name": reference["device_name"],
        "date": reference["date"],
        "helix_torque_to_turn_Nm": helix["torque_to_turn_Nm"],
        "grasp_reference": args.grasp_reference,
        "reference_grasp_turns": reference_grasp.get("turns"),
        "tolerances": {"rise": RISE_TOLERANCE, "torque": TORQUE_TOLERANCE, "grasp": GRASP_TOLERANCE},
        "candidates": rows,
        "fastest_keeping_fidelity": fastest["candidate"] if fastest else None,
    }
    write_json_atomic(args.out, result)
    table = markdown(rows, reference["device_name"], reference["date"], grasp_reference)
    if args.markdown:
        write_text_atomic(args.markdown, table)
    print(table + f"\nfastest keeping fidelity: {result['fastest_keeping_fidelity']}")


if __name__ == "__main__":
    main()
