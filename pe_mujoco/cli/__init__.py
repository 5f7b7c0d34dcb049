"""The command line: ``pe-mujoco`` and its subcommands (``main``), ``sweep`` and ``falsify``'s
parsers. The top floor: it parses, validates and calls the studies and engines below; no other
module imports it.
"""
