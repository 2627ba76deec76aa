"""Fault signature tables (the paper's Tables 3 and 6) as data, and hypothesis pruning.

Each fault predicts, per residual channel, a magnitude symbol and a slope symbol, and which
sensors it leaves stuck. Symbols:

* ``+`` / ``-``: the channel deviates up / down; ``*``: it deviates, sign depending on the
  operating point or the fault's own sign (a bias may be either); ``X``: an energy channel
  deviates (a residual of no fixed sign); ``0``: it does not deviate; ``?``: no prediction.
* slope: ``+``, ``-``, ``0``, ``*``, ``?`` as above, and ``=``: the same sign as the channel's
  magnitude (a drift moves away from zero whichever way it goes).
* ``Z``: the fault leaves a sensor's reading frozen (the paper's stuck-sensor marker).
* ``D``: the fault leaves a sensor reading its zero (a dead sensor: ``dead = [...]``). A dead
  encoder is frozen too, so its fault lists the sensor under ``may_stick``; a stuck sensor's
  fault does not list ``dead``, and a D marker rules it out.
* ``<channel>@<mode>``: the prediction in an operating mode (a hybrid system's signatures
  depend on its mode): ``loaded`` is a load of at least ``[modes.loaded] load_above`` newtons,
  under which a current-sensor gain error must also show as an offset.

Pruning follows progressive monitoring: a hypothesis goes as soon as an observed symbol
contradicts it, and also when a deviation it predicts has not shown within that channel's
``delay`` (thermal effects take minutes, current effects a second or two).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

MAGNITUDES = ("+", "-", "*", "X", "0", "?")
SLOPES = ("+", "-", "0", "*", "=", "?")


@dataclass(frozen=True)
class Signature:
    """A fault's signature: magnitude and slope of each residual, its modes and its delay."""
    fault: str
    label: str
    magnitude: dict[str, str]
    slope: dict[str, str]
    stuck: tuple[str, ...] = ()  # sensors it must leave frozen
    may_stick: tuple[str, ...] = ()  # sensors it may leave frozen
    modes: dict[str, dict[str, str]] = field(default_factory=dict)  # mode → channel → symbol
    dead: tuple[str, ...] = ()  # sensors it must leave reading zero (D)

    def predicts(self, channel: str, mode: str | None) -> str:
        """The symbol the fault predicts on ``channel`` in operating ``mode``."""
        if mode is not None and channel in self.modes.get(mode, {}):
            return self.modes[mode][channel]
        return self.magnitude[channel]


@dataclass
class SignatureTable:
    """A model's signature table: channels, delays, modes and the faults' signatures."""
    model: int
    channels: tuple[str, ...]
    delay: dict[str, float]
    stuck_delay: float
    faults: dict[str, Signature] = field(default_factory=dict)
    #: mode name → its condition (``load_above``: newtons of load, either direction)
    modes: dict[str, dict[str, float]] = field(default_factory=dict)

    def mode_of(self, load: float) -> str | None:
        """The operating mode at ``load`` (None: none of the table's)."""
        for name, cond in self.modes.items():
            if abs(load) >= cond.get("load_above", float("inf")):
                return name
        return None

    @classmethod
    def load(cls, path: str | Path) -> SignatureTable:
        """A signature table from a TOML file."""
        where = str(path)
        try:
            data = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ValueError(f"{where}: cannot read the signature table ({exc})") from None
        return cls.from_dict(data, where)

    @classmethod
    def shipped(cls, model: int) -> SignatureTable:
        """The shipped table of Model ``model``."""
        text = resources.files("reasoning.diagnosis").joinpath(
            f"data/model{model}_signatures.toml").read_text()
        return cls.from_dict(tomllib.loads(text), f"model{model}_signatures.toml")

    @classmethod
    def from_dict(cls, data: dict, where: str = "<table>") -> SignatureTable:
        """A signature table from a parsed table; an error names ``where``."""
        try:
            channels = tuple(data["channels"])
            table = cls(int(data["model"]), channels,
                        {c: float(data["delay"][c]) for c in channels},
                        float(data.get("stuck_delay", 3.0)),
                        modes={m: {k: float(v) for k, v in cond.items()}
                               for m, cond in data.get("modes", {}).items()})
            for entry in data["fault"]:
                name = entry["name"]
                mag = {c: entry.get(c, "0") for c in channels}
                slope = {c: entry.get(f"{c}_slope", "?") for c in channels}
                modes: dict[str, dict[str, str]] = {}
                for key, value in entry.items():
                    if "@" in key:
                        c, _, m = key.partition("@")
                        if c not in channels or m not in table.modes:
                            raise ValueError(f"fault {name!r}: {key} names no channel/mode")
                        modes.setdefault(m, {})[c] = value
                for c in channels:
                    symbols = [mag[c]] + [v[c] for v in modes.values() if c in v]
                    if any(x not in MAGNITUDES for x in symbols) or slope[c] not in SLOPES:
                        raise ValueError(f"fault {name!r}, channel {c}: unknown symbol")
                table.faults[name] = Signature(name, entry.get("label", name), mag, slope,
                                               tuple(entry.get("stuck", ())),
                                               tuple(entry.get("may_stick", ())), modes,
                                               tuple(entry.get("dead", ())))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{where}: missing or malformed entry {exc}") from None
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        return table

    # -- consistency ----------------------------------------------------------------------------

    def consistent(self, fault: str, t: float, t_detect: float, magnitudes: dict[str, str],
                   slopes: dict[str, str], stuck: set[str], mode: str | None = None,
                   dead: frozenset[str] | set[str] = frozenset()) -> bool:
        """Whether ``fault`` explains everything seen by time ``t`` (in ``mode``).

        ``stuck`` and ``dead``: the sensors with a ``Z`` and a ``D`` marker.
        """
        sig = self.faults[fault]
        for c in self.channels:
            predicted, seen = sig.predicts(c, mode), magnitudes.get(c)
            if seen is None:
                if predicted in ("+", "-", "*", "X") and t - t_detect > self.delay[c]:
                    return False
                continue
            if not _magnitude_ok(predicted, seen):
                return False
            s_pred, s_seen = sig.slope[c], slopes.get(c)
            if s_seen is not None and not _slope_ok(s_pred, s_seen, seen):
                return False
        if not stuck <= set(sig.stuck) | set(sig.may_stick) or not dead <= set(sig.dead):
            return False
        late = t - t_detect > self.stuck_delay
        return not ((set(sig.stuck) - stuck or set(sig.dead) - dead) and late)

    def prune(self, candidates: list[str], t: float, t_detect: float,
              magnitudes: dict[str, str], slopes: dict[str, str],
              stuck: set[str], mode: str | None = None,
              dead: frozenset[str] | set[str] = frozenset()) -> list[str]:
        """The candidates consistent with the symbols seen so far."""
        return [f for f in candidates
                if self.consistent(f, t, t_detect, magnitudes, slopes, stuck, mode, dead)]


def _magnitude_ok(predicted: str, seen: str) -> bool:
    if predicted == "?":
        return True
    if predicted == "*":
        return seen in ("+", "-")
    return predicted == seen


def _slope_ok(predicted: str, seen: str, magnitude: str) -> bool:
    if predicted == "?":
        return True
    if predicted == "*":
        return seen in ("+", "-")
    if predicted == "=":
        return seen == magnitude
    return predicted == seen
