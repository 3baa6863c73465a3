"""semsight-bench: a benchmark for semantic foresight (room-level BEV map prediction) and navigation."""

__version__ = "0.1.0"
