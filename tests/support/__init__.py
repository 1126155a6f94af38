"""Helpers shared by the tests of every tier: a Zenoh router on loopback and its waits,
record factories, small models, databases of their own, and the running services (the SDL,
the xApp, the rApp's stack, everything at once). Fixtures live in the conftest files and
build on these; no test imports another test's module."""
