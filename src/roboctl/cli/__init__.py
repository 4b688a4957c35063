"""The ``roboctl`` command line.

Parsing needs only the standard library and the scenario's field table, so ``roboctl --help``
answers at once; each command's module, and with it Pinocchio, MuJoCo and the rest, is imported
only when that command runs.
"""

from __future__ import annotations

import importlib
import logging
import sys
from collections.abc import Sequence

from roboctl.cli.parser import build_parser
from roboctl.errors import RoboctlError

#: The module and function of each command (``robots --inspect`` is its own function).
_COMMANDS = {
    "robots": ("robots", "robots"),
    "inspect": ("robots", "inspect"),
    "run": ("scenario_commands", "run_command"),
    "compare": ("scenario_commands", "compare_command"),
    "advise": ("scenario_commands", "advise_command"),
    "sweep": ("sweep", "sweep"),
    "tune": ("tune", "tune"),
    "rt": ("realtime", "realtime"),
    "train": ("learning", "train"),
    "demo": ("demo", "demo"),
    "replay": ("logs", "replay"),
    "log": ("logs", "log_convert"),
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``roboctl`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    # Library warnings (a safety trip, a saturated gain) as one line each, like the errors.
    logging.basicConfig(format="roboctl: warning: %(message)s", level=logging.WARNING)
    command = "inspect" if args.command == "robots" and args.inspect is not None else args.command
    module_name, function = _COMMANDS[command]
    try:
        module = importlib.import_module(f"roboctl.cli.{module_name}")
        from rich.console import Console

        status = getattr(module, function)(args, Console())
    except (RoboctlError, ValueError, ImportError, FileNotFoundError) as e:
        for line in str(e).splitlines() or [type(e).__name__]:
            print(f"roboctl: error: {line}", file=sys.stderr)
        return 2
    return 0 if status is None else int(status)


if __name__ == "__main__":
    raise SystemExit(main())
