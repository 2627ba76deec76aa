"""Two NI PCI-6259 cards in software, wired to the stand's sensors, streaming over CAN FD."""

from .card import CardRack, NI6259Card
from .channel_map import CardWiring, Wire, load_channel_map

__all__ = ["CardRack", "CardWiring", "NI6259Card", "Wire", "flea_rack", "load_channel_map"]


def flea_rack(sensors, bus, seed: int = 0, channel_map=None) -> CardRack:
    """Dev1 (low speed) and Dev2 (high speed) as the FLEA stand wires them, on ``bus``."""
    wiring = load_channel_map(channel_map)
    cards = [NI6259Card(w, sensors, bus, seed) for w in wiring.values()]
    return CardRack(bus, cards)
