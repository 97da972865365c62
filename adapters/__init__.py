"""Adapters from terresoro's messages to other ecosystems' formats (Foxglove today).

An adapter imports ``common`` and its ecosystem's library, never an agent, so that both a
live agent (``agents/view``) and an offline tool (``agents/recorder``'s export) can use it.
"""
