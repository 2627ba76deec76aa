"""A compiled module's numba cache goes when a module it takes code from changes."""

from __future__ import annotations

import types

from drivers.numba_cache import depends_on


def test_the_cache_is_dropped_when_a_dependency_changes(tmp_path) -> None:
    kernel = tmp_path / "kernel.py"
    kernel.write_text("# compiled here\n")
    physics = tmp_path / "physics.py"
    physics.write_text("LEVELS = 12\n")
    dependency = types.ModuleType("physics")
    dependency.__file__ = str(physics)
    cache = tmp_path / "__pycache__"
    cache.mkdir()

    def build() -> list[str]:
        for name in ("kernel.step-20.py311.nbi", "kernel.step-20.py311.1.nbc"):
            (cache / name).write_bytes(b"compiled")
        return sorted(p.name for p in cache.glob("kernel.*.nb?"))

    built = build()
    depends_on(str(kernel), dependency)  # first sight: nothing to compare with, so drop
    assert not list(cache.glob("kernel.*.nb?"))
    assert build() == built
    depends_on(str(kernel), dependency)  # unchanged: the cache stays
    assert sorted(p.name for p in cache.glob("kernel.*.nb?")) == built
    physics.write_text("LEVELS = 14\n")
    depends_on(str(kernel), dependency)  # changed: the frozen copy goes
    assert not list(cache.glob("kernel.*.nb?"))
    (cache / "other.step-3.py311.nbi").write_bytes(b"x")
    depends_on(str(kernel), dependency)
    assert (cache / "other.step-3.py311.nbi").exists()  # only this module's cache
