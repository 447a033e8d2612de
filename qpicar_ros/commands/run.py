"""`qpicar run` (not written yet)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="(not written yet)")
    p.set_defaults(func=lambda args: print("qpicar run: not written yet") or 2)
