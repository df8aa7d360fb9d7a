"""Process entry of the ``mecanav`` command: signal handling first, then the command line.

SIGINT and SIGTERM are handled from the first moment (before the heavy imports of the command
line), so that an interrupt during start-up exits 130 or 143 like one at any later moment,
and any temporary folder left when the process ends is removed.
"""

from __future__ import annotations

import sys

from mecanav import interrupts


def main() -> None:
    """Run the ``mecanav`` command; exit 130 (SIGINT) or 143 (SIGTERM) when interrupted."""
    interrupts.install()
    try:
        try:
            from mecanav.cli import main as cli_main

            interrupts.check()
            cli_main()
        finally:
            with interrupts.deferred():
                interrupts.remove_tracked()
    except KeyboardInterrupt:
        sys.stderr.write("mecanav: interrupted\n")
        sys.exit(interrupts.exit_code())
    except ImportError:
        # an interrupt inside a compiled extension's import surfaces as its ImportError
        if interrupts.received() is None:
            raise
        sys.stderr.write("mecanav: interrupted\n")
        sys.exit(interrupts.exit_code())


if __name__ == "__main__":
    main()
