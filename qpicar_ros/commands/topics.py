"""`qpicar topics` (not written yet)."""


def register(subparsers) -> None:
    p = subparsers.add_parser("topics", help="(not written yet)")
    p.set_defaults(func=lambda args: print("qpicar topics: not written yet") or 2)
