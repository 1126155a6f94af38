"""Radio maps and the channel models that produce them (the library's ground floor)."""

from uavoran.radio.radiomap import RadioMap

__all__ = ["RadioMap"]
