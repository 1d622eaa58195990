"""Rigs served over the network: ``handeye rig serve`` and plant ``remote``.

- :mod:`.wire` — the protocol's messages (msgpack, versioned, checked against a schema)
- :mod:`.describe` — a plant's description and readings as wire data
- :mod:`.server` — :class:`~handeye_hal.remote.server.RigServer`, one plant served to one
  controller at a time (lock-step or real time, safe state when the controller is lost)
- :mod:`.link` — the controller's end of the protocol (numbered requests, timeouts, late answers)
- :mod:`.client` — :class:`~handeye_hal.remote.client.RemotePlant`, the served plant used
  as a plant of this process

Needs the ``remote`` extra (pyzmq, msgpack); docs/rigs.md describes the protocol.
"""
