"""JSON parsing with a nesting limit, for every file and metadata string we read.

What we write nests at most four levels (a ``run.json`` holding a profile); a file nested far
deeper is not ours. Python's parser recurses per level and raises ``RecursionError`` near a
thousand, a traceback where we promise one line; :func:`loads` refuses it as malformed JSON
instead, as the YAML reader caps its nesting (``profiles.MAX_YAML_DEPTH``).
"""

from __future__ import annotations

import json
import math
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


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e999: no number we write, and inf where a reader expects a measurement
        raise ValueError(f"number {text[:20]} out of range")
    return value


def loads(text: str | bytes, **kwargs: Any) -> Any:
    """``json.loads(text, **kwargs)``, refusing nesting deeper than :data:`MAX_JSON_DEPTH` and numbers
    that overflow a float (``1e999``) or exceed Python's integer digit limit.

    Raises:
        json.JSONDecodeError: malformed JSON, nested too deeply or a number out of range (a ``ValueError``,
            so a reader's existing handler for bad JSON names the file).
    """
    doc = text if isinstance(text, str) else ""
    kwargs.setdefault("parse_float", _finite_float)
    try:
        value = json.loads(text, **kwargs)
        too_deep = depth(value) > MAX_JSON_DEPTH
    except RecursionError:  # the parser's own stack ran out first
        too_deep = True
    except json.JSONDecodeError:
        raise
    except ValueError as exc:  # an overflowing float, an integer of over 4300 digits
        raise json.JSONDecodeError(str(exc).splitlines()[0][:80], doc, 0) from None
    if too_deep:
        raise json.JSONDecodeError(f"nested deeper than {MAX_JSON_DEPTH} levels", doc, 0)
    return value
