"""Wire contract of graspcycle (DESIGN §4): message types, msgpack codec, key expressions, zenoh helpers."""
