"""The ``iwm-cosim`` command line (the command-line contract of docs/design.md, section 9).

Exit codes: 0 success, 2 user error (bad input, named in one line on stderr), 1 failed
simulation, 130 interrupted (Ctrl-C or SIGTERM; what was recorded is written). With ``--json`` a
reporting command prints exactly one JSON object on stdout; progress, FMU warnings and errors go
to stderr. Python-level prints of in-process FMUs are sent to stderr too, so stdout stays clean.
"""

from orchestrator.cli.main import entry, main
from orchestrator.cli.parser import build_parser

__all__ = ["main", "entry", "build_parser"]
