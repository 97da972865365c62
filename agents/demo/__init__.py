"""The demo (``terresoro demo``): a private router and every agent as its own process on the
simulator, with live progress, a summary and the run's figure."""
