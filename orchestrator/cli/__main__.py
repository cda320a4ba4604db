"""``python -m orchestrator.cli``: the ``iwm-cosim`` command."""

from orchestrator.cli.main import entry

entry()
