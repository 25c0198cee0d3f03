"""Shared plumbing of the service, imported by every layer above and importing none of them.

errors (the domain error hierarchy and its one problem+json handler), responses (orjson
responses), routing (orjson request bodies), limits (body size), prometheus (HTTP metrics),
security (tokens and the calling principal), settings, server (the API processes), schemas
(shared field types and the method choices of every solve), deps (typed dependencies of the
app's state) and pagination (``limit``/``offset`` lists).
"""
