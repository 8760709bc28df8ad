"""The `semnav` executable: the CLI, with a Ctrl-C during start-up (imports, building the
command line: about half a second) ending as quietly as one during a command does, instead of
in a traceback."""

from __future__ import annotations

import sys

EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report (cli.EXIT_INTERRUPTED)


def main() -> None:
    try:
        from semnav.cli import app

        app()
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(EXIT_INTERRUPTED)
