"""lejON on a bus: the library (key layout, codec, bus bridge, client, shared maths, profiles)."""
