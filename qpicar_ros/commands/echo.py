"""`qpicar echo` (not written yet)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("echo", help="(not written yet)")
    p.set_defaults(func=lambda args: print("qpicar echo: not written yet") or 2)
