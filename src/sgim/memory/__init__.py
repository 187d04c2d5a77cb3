"""The episodic memory D and its nearest-neighbour indexes."""

from .episodes import Memory
from .index import NNIndex

__all__ = ["Memory", "NNIndex"]
