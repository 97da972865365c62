"""The Foxglove view agent: ``terresoro view`` serves the bus to Foxglove, live."""
