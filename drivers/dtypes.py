"""Byte offsets of a numpy record's fields, for the codecs that pack and parse records in bulk.

numpy types ``dtype.fields`` and ``dtype.names`` as optional (a plain dtype has neither); the
codecs only ask records, so these refuse a dtype without fields once instead of at every use.
"""

from __future__ import annotations

import numpy as np


def field_names(record: np.dtype) -> tuple[str, ...]:
    """The record's field names in order (a dtype without fields is a programming error)."""
    if record.names is None:
        raise TypeError(f"{record} is not a record dtype")
    return record.names


def field_offset(record: np.dtype, name: str) -> int:
    """Where field ``name`` starts in one record, in bytes."""
    if record.fields is None:
        raise TypeError(f"{record} is not a record dtype")
    return int(record.fields[name][1])
