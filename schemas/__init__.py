"""The wire contract of lejON on a bus: msgspec Structs of every message, nothing else.

This package imports nothing of the project, so that a client can depend on it alone and
other languages can use the JSON Schema exported from it (`lejon schema export`).
"""
