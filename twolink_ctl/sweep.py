"""``python -m twolink_ctl.sweep``: the command (:mod:`twolink_ctl.cli.sweep`).

Only for running: its ``main`` is :func:`twolink_ctl.cli.sweep.main`, which
is what the ``twolink-sweep`` script calls.  (Importing this module would
bind the package attribute ``twolink_ctl.sweep`` to it, over the function tc.sweep.)
"""

import sys

if __name__ == "__main__":
    from .cli.sweep import main

    sys.exit(main())
