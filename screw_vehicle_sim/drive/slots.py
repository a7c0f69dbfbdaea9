"""Named entries of the drive chain's state arrays, read and written as attributes.

The kernels step a chain's state as int64 and float64 arrays (``chain.INT_FIELDS``,
``chain.FLOAT_FIELDS``; a row a chain for a craft's chains stepped in one call); the state
objects (``DriveState``, ``PidState``, ``EncoderState``) name the entries of those arrays, so a
test or the node reads ``state.pid.prev_input`` or sets ``state.power`` as on a dataclass."""
from __future__ import annotations

import operator


class ArraySlot:
    """Entry ``index`` of the array held in attribute ``store``, as a Python ``kind``."""

    def __init__(self, store: str, index: int, kind: type = int):
        self.store, self.index, self.kind = store, index, kind

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return self.kind(getattr(obj, self.store)[self.index])

    def __set__(self, obj, value):
        # an int entry takes integers only (numpy would truncate 50.7 to 50 without a word)
        getattr(obj, self.store)[self.index] = operator.index(value) if self.kind is int else value
