"""numba's on-disk cache, kept honest about the modules a compiled function takes in.

numba checks a cached function against its own source file only. A kernel that calls a
compiled function of another module, or reads its constants, has that code frozen into its
cache: after the other module changes, the kernel runs the old code until its own file
changes too, with no warning (the stand's kernel kept recording no jam level after
``physics.record_history`` had learnt to). :func:`depends_on` drops a module's cached
functions when any module it names has changed since they were compiled.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType


def depends_on(module_file: str, *modules: ModuleType) -> None:
    """Drop ``module_file``'s numba cache if any of ``modules`` changed since it was built.

    Call it after the imports, before the first compiled call. A read-only install keeps its
    cache as shipped.
    """
    source = Path(module_file)
    digest = hashlib.sha1()
    for module in modules:
        digest.update(Path(module.__file__ or "").read_bytes())
    folder = source.parent / "__pycache__"
    stamp = folder / f"{source.stem}.depends"
    if stamp.is_file() and stamp.read_text() == digest.hexdigest():
        return
    try:
        for cached in folder.glob(f"{source.stem}.*.nb[ic]"):
            cached.unlink(missing_ok=True)
        folder.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return  # a read-only install: its cache is the one it was shipped with
