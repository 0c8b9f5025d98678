"""`dgail`: parse options, build a config, call the dgail library, print with rich. The app and
what the commands share are in cli/app.py; each *_cmds module registers its commands on import."""

from __future__ import annotations

import sys

from dgail_cli.app import app

# registered in this order (the order of `dgail --help`)
from dgail_cli import train_cmds, export_cmds, sweep_cmds, report_cmds  # noqa: E402,F401,I001
from dgail_cli import expert_cmds, demos_cmds  # noqa: E402,F401


def main() -> None:
    from dgail.nets import flush_denormals

    flush_denormals()  # before torch starts its threads, so they inherit it
    app()


if __name__ == "__main__":
    sys.exit(main())
