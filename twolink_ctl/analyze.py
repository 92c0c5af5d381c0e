"""``python -m twolink_ctl.analyze``: the command (see :mod:`twolink_ctl.cli.analyze`)."""

import sys

from .cli.analyze import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
