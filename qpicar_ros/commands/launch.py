"""`qpicar launch` (not written yet)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("launch", help="(not written yet)")
    p.set_defaults(func=lambda args: print("qpicar launch: not written yet") or 2)
