"""The Foxglove view of the bus, shared by ``terresoro view`` (live, over Foxglove's
WebSocket protocol) and ``terresoro log export --foxglove`` (an MCAP file Foxglove opens).

Pure conversions from the bus messages of :mod:`common.messages` to Foxglove's well-known
schemas (``foxglove.messages``, protobuf encoded by the official ``foxglove-sdk``), and the
:class:`~adapters.foxglove.model.ViewModel` that keeps what a view needs between messages (the
world, the plans, the measured path, the limb state) and logs to a ``foxglove.Context``,
whatever sink (WebSocket server or MCAP writer) listens to that context. Nothing here knows
Zenoh. Channel names and what each shows: ``docs/view.md``.
"""
