"""Shared message schemas, encoding and Zenoh transport of rollerwalk.

Everything two rollerwalk processes exchange is defined here once: typed
schemas with a schema version (`rwlink.messages`), the binary codec with
validation on decode (`rwlink.codec`), key expressions (`rwlink.keys`), the
Zenoh session settings (`rwlink.session`) and the lockstep clock protocol
(`rwlink.clock`).
"""
