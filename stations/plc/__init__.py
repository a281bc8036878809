"""A station's simulated PLC: the I/O image of named tags, the fixed scan cycle, interlocks and the watchdog."""
