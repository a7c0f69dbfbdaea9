"""Writing a file so that no reader, crash or second writer ever sees half of it."""
from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path, suffix: str = "") -> Iterator[Path]:
    """A temporary file beside ``path`` to write to; renamed onto ``path`` when the block ends
    (``os.replace``: atomic on one file system), removed if it raises. Its name is this
    process's and this call's own (campaign workers may write the same file at once), hidden,
    and ends with ``suffix`` (``.npz``: numpy's ``savez`` adds it to a name without)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
