"""The data-driven stage: a fault-feature table (the paper's Table 4) and the diagnoser tree.

The table gives, for every fault, the level each feature takes (vibration energy zero, low,
nominal or high against a healthy nut at the same motion). A tree over an ambiguity group
asks first the feature that splits the group most evenly — the smallest largest part, then
the most parts — and recurses on each part with the features left; that is the intent of
the paper's Algorithm 1 (its printed loop condition, read literally, stops before the first
split). A fault may leave a feature unconstrained (``?``): it then stays in every part. In
lazy mode only the path the data takes is built, and a feature is computed only when the
group in hand needs it: the 20 kHz features cost more than the whole model stage.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class Feature:
    name: str
    levels: tuple[str, ...]
    edges: tuple[float, ...]  # level k covers edges[k-1] ≤ value < edges[k]
    default: str

    def level(self, value: float) -> str:
        for k, edge in enumerate(self.edges):
            if value < edge:
                return self.levels[k]
        return self.levels[-1]


@dataclass
class FeatureTable:
    features: dict[str, Feature]
    table: dict[str, dict[str, str]] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path) -> FeatureTable:
        return cls.from_dict(tomllib.loads(Path(path).read_text()))

    @classmethod
    def shipped(cls) -> FeatureTable:
        text = resources.files("reasoning.diagnosis").joinpath("data/fault_features.toml")
        return cls.from_dict(tomllib.loads(text.read_text()))

    @classmethod
    def from_dict(cls, data: dict) -> FeatureTable:
        features = {}
        for name, spec in data["feature"].items():
            levels = tuple(spec["levels"])
            edges = tuple(float(e) for e in spec.get("edges", ()))
            if edges and len(edges) != len(levels) - 1:
                raise ValueError(f"feature {name}: {len(levels)} levels need "
                                 f"{len(levels) - 1} edges")
            features[name] = Feature(name, levels, edges, spec.get("default", levels[0]))
        return cls(features, {f: dict(v) for f, v in data.get("fault", {}).items()})

    def level_of(self, fault: str, feature: str) -> str:
        return self.table.get(fault, {}).get(feature, self.features[feature].default)


def partition(group: list[str], feature: str, ft: FeatureTable) -> dict[str, list[str]]:
    """The group split by the level each fault predicts; a fault whose level is ``?`` (the
    feature says nothing about it) belongs to every part."""
    parts: dict[str, list[str]] = {}
    anywhere = [f for f in group if ft.level_of(f, feature) == "?"]
    for fault in group:
        level = ft.level_of(fault, feature)
        if level != "?":
            parts.setdefault(level, []).append(fault)
    if not parts:
        return {"?": list(group)}
    for part in parts.values():
        part.extend(anywhere)
        part.sort(key=group.index)
    return parts


def best_feature(group: list[str], features: list[str], ft: FeatureTable) -> str | None:
    """The feature whose partition of ``group`` is most balanced; None if none splits it."""
    best, score = None, None
    for f in features:
        parts = partition(group, f, ft)
        if len(parts) < 2:
            continue
        key = (max(len(p) for p in parts.values()), -len(parts), f)
        if score is None or key < score:
            best, score = f, key
    return best


@dataclass
class Node:
    group: list[str]
    feature: str | None = None
    children: dict[str, Node] = field(default_factory=dict)

    def leaves(self) -> list[list[str]]:
        if not self.children:
            return [self.group]
        return [leaf for child in self.children.values() for leaf in child.leaves()]


def build_tree(group: list[str], ft: FeatureTable, features: list[str] | None = None) -> Node:
    """The whole diagnoser tree over ``group`` (eager mode)."""
    features = list(ft.features) if features is None else features
    node = Node(list(group))
    f = best_feature(group, features, ft)
    if f is None:
        return node
    node.feature = f
    rest = [g for g in features if g != f]
    for level, part in partition(group, f, ft).items():
        node.children[level] = build_tree(part, ft, rest)
    return node


def lazy_isolate(group: list[str], ft: FeatureTable,
                 evaluate: Callable[[str], str | None]) -> tuple[list[str], list[tuple[str, str]]]:
    """Walk the tree along the data: ``evaluate(feature)`` computes one feature's level (or
    None when the data cannot say). Returns the final group and the (feature, level) asked."""
    features = list(ft.features)
    asked: list[tuple[str, str]] = []
    while len(group) > 1:
        f = best_feature(group, features, ft)
        if f is None:
            break
        features.remove(f)
        level = evaluate(f)
        if level is None:
            continue
        asked.append((f, level))
        parts = partition(group, f, ft)
        anywhere = [g for g in group if ft.level_of(g, f) == "?"]
        # a level no hypothesis predicts leaves those that predict nothing, or the group as
        # it was: the features judge only among the model stage's survivors, never empty it
        group = parts.get(level, anywhere or group)
    return group, asked
