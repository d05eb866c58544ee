"""The `pp` commands of pp_bringup, one module each; every module's `add_*_parser` is a
`pp.commands` entry point (setup.py) that adds its command and sets its handler."""
