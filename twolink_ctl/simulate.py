"""``python -m twolink_ctl.simulate``: the command (:mod:`twolink_ctl.cli.simulate`).

Only for running: its ``main`` is :func:`twolink_ctl.cli.simulate.main`, which
is what the ``twolink-simulate`` script calls.  (Importing this module would
bind the package attribute ``twolink_ctl.simulate`` to it, over the function tc.simulate.)
"""

import sys

if __name__ == "__main__":
    from .cli.simulate import main

    sys.exit(main())
