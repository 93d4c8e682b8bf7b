"""The command groups of `quad-gcs`, one module each; gcs/cli.py builds the parser from
their `add_parsers(commands)` and runs the handler each sets (`handler(args) -> exit code`).

common (exit codes, argument types, the link), key, status, mission, flight (arm,
disarm, takeoff, start, hold, rtl, land, goto, mode), fly, params.
"""
