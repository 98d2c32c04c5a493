"""The command line of system identification: `sysid` and `excitation`.

Imported by the CLI at start-up, so it imports nothing heavy at module level: the simulator
and the optimisers load when a command runs.
"""

from __future__ import annotations

from pathlib import Path

from warp_nutbolt.config.sim import ConfigError

SYSID_COMMANDS = ("sysid", "excitation")
METHODS = ("pso+lm", "pso", "lm", "gradient", "both")
CRITERIA = ("condition", "a-optimal", "min-singular")


def add_sysid_parsers(sub, positive_int, device) -> None:
    si = sub.add_parser("sysid", help="identify stiffness, friction and masses from a joint log (particle swarm, then Levenberg-Marquardt)")
    src = si.add_mutually_exclusive_group(required=True)
    src.add_argument("--data", type=Path, help="joint log: ours (.csv/.npz: time, target_q1-6, q1-6, qd1-6) or a ur_rtde startFileRecording CSV")
    src.add_argument("--synthetic", action="store_true", help="make a log from known parameters and identify them back")
    si.add_argument("--params", default="stiffness,friction,masses", help="groups to identify, comma separated (stiffness, friction, masses)")
    si.add_argument("--particles", type=positive_int, default=32, help="swarm size: one simulated world per particle")
    si.add_argument("--iterations", type=positive_int, default=30, help="swarm iterations")
    si.add_argument("--lm-iterations", type=positive_int, default=10, help="Levenberg-Marquardt iterations after the swarm (methods pso+lm, lm)")
    si.add_argument("--method", choices=METHODS, default="pso+lm", help="pso+lm: the swarm's best refined by Levenberg-Marquardt; gradient: Featherstone + wp.Tape, stiffness only; both: pso and gradient")
    si.add_argument("--excitation", type=Path, default=None, help="with --synthetic: the trajectory file (from `excitation`) the synthetic arm tracks, instead of three sines")
    si.add_argument("--seconds", type=float, default=3.0, help="length of the three-sine synthetic log [s]")
    si.add_argument("--seed", type=int, default=0)
    si.add_argument("--device", type=device, default="cpu")
    si.add_argument("--out", type=Path, required=True)

    ex = sub.add_parser("excitation", help="design an excitation trajectory that makes the identified parameters visible (CSV + JSON, for play-ur)")
    ex.add_argument("--out", type=Path, required=True, help="CSV to write; the JSON sidecar goes beside it")
    ex.add_argument("--seconds", type=float, default=12.0, help="duration [s], including a 1 s ramp at either end (default 12)")
    ex.add_argument("--seed", type=int, default=0)
    ex.add_argument("--generations", type=positive_int, default=6, help="cross-entropy search generations (default 6)")
    ex.add_argument("--population", type=positive_int, default=8, help="candidates per generation, simulated in one batch (default 8)")
    ex.add_argument("--criterion", choices=CRITERIA, default="condition", help="condition: the Jacobian's condition number (default); a-optimal: the expected squared parameter error; min-singular: the Jacobian's smallest singular value")
    ex.add_argument("--rate", type=float, default=500.0, help="sample rate [Hz] (500: the e-Series controller's servoJ rate)")
    for name, unit in (("velocity", "rad/s"), ("acceleration", "rad/s^2"), ("jerk", "rad/s^3")):
        ex.add_argument(f"--{name}", type=float, default=None, help=f"joint bound [{unit}] (default: the UR5e ceiling of hardware/limits.py)")
    ex.add_argument("--device", type=device, default="cpu")


def check_sysid_args(args) -> None:
    """Refuse misuse before anything is built (ConfigError: exit 2)."""
    if args.command == "excitation":
        from warp_nutbolt.hardware.limits import UR5E
        from warp_nutbolt.sysid.excitation import RAMP_S

        if args.seconds < 2 * RAMP_S + 1:
            raise ConfigError(f"--seconds {args.seconds}: an excitation needs at least {2 * RAMP_S + 1:g} s (two {RAMP_S:g} s ramps and motion between)")
        if not args.rate > 0:
            raise ConfigError(f"--rate {args.rate}: give a positive rate in Hz, e.g. 500")
        for name in ("velocity", "acceleration", "jerk"):
            value, ceiling = getattr(args, name), getattr(UR5E, name)
            if value is not None and not 0 < value <= ceiling:
                raise ConfigError(f"--{name} {value}: must be above 0 and at most the UR5e's {ceiling:g} (hardware/limits.py)")
        return
    from warp_nutbolt.sysid.params import ParamSpace

    ParamSpace([g.strip() for g in args.params.split(",") if g.strip()])  # names the allowed groups
    if args.data is not None and not args.data.is_file():
        raise ConfigError(f"--data {args.data}: no such log")
    if args.method == "gradient" and args.params != "stiffness":
        raise ConfigError("--method gradient refines the stiffness groups only: pass --params stiffness")
    if args.excitation is not None and not args.synthetic:
        raise ConfigError("--excitation makes a synthetic log: use it with --synthetic (a real log already holds its trajectory)")
    if args.excitation is not None and not args.excitation.is_file():
        raise ConfigError(f"--excitation {args.excitation}: no such trajectory; write one with `warp-nutbolt excitation --out FILE`")


def run_sysid_command(args) -> dict:
    if args.command == "excitation":
        import dataclasses
        import sys

        from warp_nutbolt.hardware.limits import UR5E
        from warp_nutbolt.sysid.excitation_file import run_excitation

        limits = dataclasses.replace(UR5E, **{n: getattr(args, n) for n in ("velocity", "acceleration", "jerk") if getattr(args, n) is not None})
        return run_excitation(args.out, args.seconds, args.seed, args.generations, args.population, args.rate, limits, args.device, args.criterion,
                              progress=lambda line: print(line, file=sys.stderr, flush=True))  # fmt: skip
    from warp_nutbolt.sysid.run import run_cli

    return run_cli(args)

