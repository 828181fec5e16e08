"""A griffe extension for the API pages: Sphinx roles in docstrings become plain code spans.

The docstrings cross-reference with Sphinx roles (``:func:`run_suite```, ``:class:`~x.Agent```), which
markdown would print as ":func: run_suite". This keeps the code span and drops the role; with ``~`` only
the last dotted name is shown, as Sphinx does.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|obj|exc|const):`(~?)([^`]+)`")


def _plain(match: re.Match[str]) -> str:
    name = match.group(2)
    return f"`{name.rsplit('.', 1)[-1] if match.group(1) else name}`"


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(_plain, obj.docstring.value)
