"""`qpicar report` (not written yet)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="(not written yet)")
    p.set_defaults(func=lambda args: print("qpicar report: not written yet") or 2)
