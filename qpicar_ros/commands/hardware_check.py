"""`qpicar hardware-check` (not written yet)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("hardware-check", help="(not written yet)")
    p.set_defaults(func=lambda args: print("qpicar hardware-check: not written yet") or 2)
