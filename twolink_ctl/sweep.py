"""``python -m twolink_ctl.sweep``: the command (see :mod:`twolink_ctl.cli.sweep`).

``twolink_ctl.sweep`` is two things: the library function
:func:`twolink_ctl.sweeps.sweep` (``tc.sweep(...)``), and this module, the
command.  Importing this module (as the ``twolink-sweep`` script does)
makes Python bind the package attribute ``twolink_ctl.sweep`` to the
module, over the function; so that ``tc.sweep(...)`` still works then, the
module is callable, as :mod:`twolink_ctl.simulate` is (the documented way:
its class is set to a subclass of :class:`types.ModuleType` with
``__call__``; Python reference, "Customizing module attribute access").
"""

import sys
import types

from . import sweeps
from .cli.sweep import main

__all__ = ["main"]


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return sweeps.sweep(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

if __name__ == "__main__":
    sys.exit(main())
