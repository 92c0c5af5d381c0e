"""``python -m twolink_ctl.simulate``: the command (see :mod:`twolink_ctl.cli.simulate`).

``twolink_ctl.simulate`` is two things: the library function
:func:`twolink_ctl.simulation.simulate` (``tc.simulate(...)``), and this
module, the command.  Importing this module (``import
twolink_ctl.simulate``, as the ``twolink-simulate`` script does) makes
Python bind the package attribute ``twolink_ctl.simulate`` to the module,
over the function.  So that ``tc.simulate(...)`` still works then, the
module is callable: its class is set to a subclass of
:class:`types.ModuleType` with ``__call__``, the documented way of
customising a module object (Python reference, "Customizing module
attribute access").
"""

import sys
import types

from . import simulation
from .cli.simulate import main

__all__ = ["main"]


class _CallableModule(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return simulation.simulate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

if __name__ == "__main__":
    sys.exit(main())
