"""The actuator agent."""
