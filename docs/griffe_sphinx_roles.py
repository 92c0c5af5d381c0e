"""Griffe extension: Sphinx cross-reference roles shown as code in the API pages.

The package's docstrings follow numpydoc and use Sphinx roles such as
``:func:`simulate` `` or ``:class:`~twolink_ctl.Scenario` ``.  MkDocs would
print them literally; this extension turns each into inline code, keeping
only the last component of a name written with ``~`` (as Sphinx does).
"""

import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const):`(~?)([^`]+)`")


def _as_code(match):
    tilde, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles in every docstring griffe loads."""

    def on_instance(self, *, obj, **kwargs):
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(_as_code, obj.docstring.value)
