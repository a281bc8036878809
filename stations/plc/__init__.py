"""A station's simulated PLC: the I/O image of named tags, the fixed scan cycle, interlocks, the watchdog, its own
process (process.py) and the agent's side of it (link.py), and its view of the geometry server's world (world.py)."""
