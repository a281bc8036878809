"""The bus: Zenoh sessions and config, key expressions, msgpack codec, presence, MCAP recording and replay."""
