"""The sim agent."""
