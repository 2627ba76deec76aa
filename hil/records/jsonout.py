"""JSON the way other tools read it: every number finite, or null.

Why: Python's ``json`` writes NaN and infinity as bare ``NaN``/``Infinity``, which is not
JSON — jq, a browser's ``JSON.parse`` and most languages' parsers refuse the whole file. A
figure the run could not compute (a CRA with no crossing prediction, a tracking error of a
run shorter than its settling) is null here, and ``allow_nan=False`` makes any figure that
slips through an error at once rather than a broken file later.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def finite(value: Any) -> Any:
    """``value`` with every non-finite float (also inside dicts, lists, numpy) as None."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if isinstance(value, np.ndarray):
        return finite(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """JSON text of ``value``: non-finite numbers as null.

    Anything else as ``json`` writes it (paths and other objects by ``str``).
    """
    return json.dumps(finite(value), allow_nan=False, default=str, **kwargs)
