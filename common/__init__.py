"""terresoro's shared language: poses, messages, keys, bus, configuration, gaits, worlds.

Nothing in ``common`` imports an agent.
"""

__version__ = "0.1.0"
