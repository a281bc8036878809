"""geobdi: BDI station agents for a robotic assembly cell, with geometric reasoning over Zenoh."""

__version__ = "0.1.0"
