"""``mr-cosim twins``: the command line of the evidence that the native twins compute what
the Python twins compute (`cosim.studies.twins`)."""
from __future__ import annotations

from pathlib import Path

from cosim.errors import UsageError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "twins", help="show that the native (C) twins compute what the Python FMUs compute",
        description="Open loop, each native FMU against its Python twin on the recorded "
                    "inputs of a combined run; closed loop, the native systems against the "
                    "Python systems (passive series, controlled RMS over several seeds).")
    p.add_argument("--fmus", default="fmus", help="the folder mr-cosim build wrote "
                                                  "(default: fmus)")
    p.add_argument("--seeds", type=int, default=5, help="road seeds of the controlled "
                                                        "comparison (default 5)")
    p.add_argument("--duration", type=float, default=20.0, help="per run [s] (default 20)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_twins)


def _cmd_twins(args) -> int:
    import json

    from cosim.studies.twins import (NAMES, controlled_evidence, markdown, open_loop_evidence,
                                     passive_evidence)
    fmu_dir = Path(args.fmus)
    missing = [str(p) for p in [fmu_dir / f"{n}.fmu" for n in NAMES]
               + [fmu_dir / "native" / f"{n}.fmu" for n in NAMES] if not p.exists()]
    if missing:
        raise FileNotFoundError(f"{missing[0]} is missing: run mr-cosim build first (it "
                                "needs a C compiler for the native twins)")
    if args.seeds < 1:
        raise UsageError(f"--seeds must be >= 1 but was {args.seeds}")
    ol = open_loop_evidence(fmu_dir, duration=args.duration)
    passive = passive_evidence(fmu_dir, duration=args.duration)
    controlled = controlled_evidence(fmu_dir, seeds=args.seeds, duration=args.duration)
    if args.json:
        from cosim.engine.results import strict_json
        print(json.dumps(strict_json({"open_loop": ol, "passive": passive,
                                      "controlled": controlled}), allow_nan=False))
    else:
        print(markdown(ol, passive, controlled, args.seeds))
    return 0
