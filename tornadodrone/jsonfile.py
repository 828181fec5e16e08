"""JSON parsing with a nesting limit, for every file and metadata string we read.

What we write nests at most four levels (a ``run.json`` holding a profile); a file nested far
deeper is not ours. Python's parser recurses per level and raises ``RecursionError`` near a
thousand, a traceback where we promise one line; :func:`loads` refuses it as malformed JSON
instead, as the YAML reader caps its nesting (``profiles.MAX_YAML_DEPTH``).
"""

from __future__ import annotations

import json
from typing import Any

MAX_JSON_DEPTH = 32  # nested lists and objects


def depth(value: Any) -> int:
    """How many lists and objects nest in ``value`` (0 for a scalar); iterative, so any depth is safe."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, dict | list):
            deepest = max(deepest, level)
            stack.extend((child, level + 1) for child in (item.values() if isinstance(item, dict) else item))
    return deepest


def loads(text: str | bytes, **kwargs: Any) -> Any:
    """``json.loads(text, **kwargs)``, refusing nesting deeper than :data:`MAX_JSON_DEPTH`.

    Raises:
        json.JSONDecodeError: malformed JSON, or nested too deeply (a ``ValueError``, so a reader's
            existing handler for bad JSON names the file).
    """
    try:
        value = json.loads(text, **kwargs)
        too_deep = depth(value) > MAX_JSON_DEPTH
    except RecursionError:  # the parser's own stack ran out first
        too_deep = True
    if too_deep:
        doc = text if isinstance(text, str) else ""
        raise json.JSONDecodeError(f"nested deeper than {MAX_JSON_DEPTH} levels", doc, 0)
    return value
