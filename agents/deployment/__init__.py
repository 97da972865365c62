"""Deployment (``terresoro up``, ``terresoro certs``): a deployment file's hosts, their routers
and agents as supervised processes, systemd units, the lab CA and host certificates."""
