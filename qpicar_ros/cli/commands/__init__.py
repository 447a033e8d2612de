"""The car's `qpicar` verbs, one module each with register(subparsers) (cli/main.py: COMMANDS)."""
