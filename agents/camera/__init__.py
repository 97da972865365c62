"""The camera agent."""
