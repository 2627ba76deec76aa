"""The data-driven stage: a fault-feature table (the paper's Table 4) and the diagnoser tree.

The table gives, for every fault, the level each feature takes (vibration energy zero, low,
nominal or high against a healthy nut at the same motion). A tree over an ambiguity group
asks first the feature that splits the group most evenly — the smallest largest part, then
the most parts — and recurses on each part with the features left; that is the intent of
the paper's Algorithm 1 (its printed loop condition, read literally, stops before the first
split). A fault may leave a feature unconstrained (``?``): it then stays in every part. In
lazy mode only the path the data takes is built, and a feature is computed only when the
group in hand needs it: the 20 kHz features cost more than the whole model stage. In
eager mode (:func:`eager_isolate`) the whole tree is built first, best-first or
depth-first (:func:`build_tree`), and every feature it uses is computed before the walk.
"""

from __future__ import annotations

import heapq
import itertools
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
    """A fault feature: its levels and the edges between them."""
    name: str
    levels: tuple[str, ...]
    edges: tuple[float, ...]  # level k covers edges[k-1] ≤ value < edges[k]
    default: str

    def level(self, value: float) -> str:
        """The level of ``value``."""
        for k, edge in enumerate(self.edges):
            if value < edge:
                return self.levels[k]
        return self.levels[-1]


@dataclass
class FeatureTable:
    """The fault-feature table: features and each fault's level of each."""
    features: dict[str, Feature]
    table: dict[str, dict[str, str]] = field(default_factory=dict)

    @classmethod
    def load(cls, path: str | Path) -> FeatureTable:
        """A feature table from a TOML file."""
        return cls.from_dict(tomllib.loads(Path(path).read_text()))

    @classmethod
    def shipped(cls) -> FeatureTable:
        """The shipped feature table."""
        text = resources.files("reasoning.diagnosis").joinpath("data/fault_features.toml")
        return cls.from_dict(tomllib.loads(text.read_text()))

    @classmethod
    def from_dict(cls, data: dict) -> FeatureTable:
        """A feature table from a parsed table."""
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
        """The level ``fault`` has of ``feature`` (the feature's default where not given)."""
        return self.table.get(fault, {}).get(feature, self.features[feature].default)


def partition(group: list[str], feature: str, ft: FeatureTable) -> dict[str, list[str]]:
    """The group split by the level each fault predicts.

    A fault whose level is ``?`` (the feature says nothing about it) belongs to every part.
    """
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
    """A node of the fault-feature tree: its group, the feature it splits on, its children."""
    group: list[str]
    feature: str | None = None
    children: dict[str, Node] = field(default_factory=dict)

    def leaves(self) -> list[list[str]]:
        """The groups at the leaves."""
        if not self.children:
            return [self.group]
        return [leaf for child in self.children.values() for leaf in child.leaves()]


def build_tree(group: list[str], ft: FeatureTable, features: list[str] | None = None,
               search: str = "best_first", max_splits: int | None = None) -> Node:
    """The diagnoser tree over ``group`` (eager mode), grown by ``search``.

    * ``best_first``: the open leaf with the largest ambiguity group is split next (ties:
      the one found first), so a tree cut short by ``max_splits`` has spent its splits
      where the most faults are still told apart;
    * ``depth_first``: each split's parts in turn, to the bottom, as a recursion grows it.

    Without ``max_splits`` both grow the same, whole tree; the order matters when building
    is bounded (a feature budget, a deadline).
    """
    if search not in ("best_first", "depth_first"):
        raise ValueError(f"search must be best_first or depth_first, not {search!r}")
    features = list(ft.features) if features is None else features
    root = Node(list(group))
    # open leaves with the features still free below them; a heap keyed on group size for
    # best-first, a stack for depth-first
    order = itertools.count()
    open_: list = [(-len(group), next(order), root, features)]
    splits = 0
    while open_ and (max_splits is None or splits < max_splits):
        if search == "best_first":
            _, _, node, free = heapq.heappop(open_)
        else:
            _, _, node, free = open_.pop()
        f = best_feature(node.group, free, ft)
        if f is None:
            continue
        node.feature = f
        splits += 1
        rest = [g for g in free if g != f]
        children = list(partition(node.group, f, ft).items())
        for level, part in children:
            node.children[level] = Node(part)
        pending = [(-len(child.group), next(order), child, rest)
                   for child in node.children.values()]
        if search == "best_first":
            for item in pending:
                heapq.heappush(open_, item)
        else:  # the first part is taken next: pushed last
            open_.extend(reversed(pending))
    return root


def eager_isolate(group: list[str], ft: FeatureTable,
                  evaluate: Callable[[str], str | None], search: str = "best_first"
                  ) -> tuple[list[str], list[tuple[str, str]]]:
    """Eager mode: the whole tree over ``group`` first, every feature up front.

    Every feature the tree uses is computed up front (the cost lazy mode saves), then the tree is
    walked with those levels. A feature the data cannot give (None) grows that node's subtree again
    without it, so the walk ends where :func:`lazy_isolate`'s does.
    """
    tree = build_tree(group, ft, search=search)
    levels: dict[str, str | None] = {}

    def used(node: Node) -> list[str]:
        if node.feature is None:
            return []
        out = [node.feature]
        for child in node.children.values():
            out += [f for f in used(child) if f not in out]
        return out

    for f in used(tree):
        levels[f] = evaluate(f)
    asked: list[tuple[str, str]] = []
    node, free = tree, list(ft.features)
    while node.feature is not None and len(node.group) > 1:
        f = node.feature
        free = [g for g in free if g != f]
        level = levels.get(f)
        if level is None:  # not computable: the rest of the tree without this feature
            node = build_tree(node.group, ft, free, search=search)
            for g in used(node):
                if g not in levels:
                    levels[g] = evaluate(g)
            continue
        asked.append((f, level))
        anywhere = [g for g in node.group if ft.level_of(g, f) == "?"]
        child = node.children.get(level)
        if child is None:  # a level no hypothesis predicts: as lazy_isolate keeps it
            return (anywhere or node.group), asked
        node = child
    return node.group, asked


def lazy_isolate(group: list[str], ft: FeatureTable,
                 evaluate: Callable[[str], str | None]) -> tuple[list[str], list[tuple[str, str]]]:
    """Walk the tree along the data.

    ``evaluate(feature)`` computes one feature's level (or None when the data cannot say). Returns
    the final group and the (feature, level) asked.
    """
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
