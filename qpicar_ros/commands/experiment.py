"""`qpicar experiment` (not written yet)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("experiment", help="(not written yet)")
    p.set_defaults(func=lambda args: print("qpicar experiment: not written yet") or 2)
