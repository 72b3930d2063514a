"""``mr-cosim identify-damper``: the command line of the damper identification
(`cosim.studies.damper_identification`)."""
from __future__ import annotations


def add_parser(sub) -> None:
    """``mr-cosim identify-damper``."""
    p = sub.add_parser("identify-damper", help="identify the MR damper coefficients and "
                                               "print the equivalent damping they give",
                       description="Identify the coefficients of eq. (11) so that the "
                                   "damper's equivalent viscous damping spans the paper's "
                                   "1200 to 2700 N*s/m at the passive car's RMS suspension "
                                   "velocity on the class D road at 40 km/h, and print the "
                                   "equivalent damping of the shipped defaults.")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_identify_damper)


def _cmd_identify_damper(args) -> int:
    import json

    from cosim.studies.damper_identification import identification, identification_text
    result = identification()
    if args.json:
        print(json.dumps(result))
        return 0
    print(identification_text(result))
    return 0
