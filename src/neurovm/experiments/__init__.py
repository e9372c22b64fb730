"""Experiments of the paper (validation §3.4, training §3.5) as CLI commands."""
