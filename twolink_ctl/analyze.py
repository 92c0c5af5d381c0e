"""``python -m twolink_ctl.analyze``: the command (:mod:`twolink_ctl.cli.analyze`).

Only for running: its ``main`` is :func:`twolink_ctl.cli.analyze.main`, which
is what the ``twolink-analyze`` script calls.  (Importing this module would
bind the package attribute ``twolink_ctl.analyze`` to it.)
"""

import sys

if __name__ == "__main__":
    from .cli.analyze import main

    sys.exit(main())
