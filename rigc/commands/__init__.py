"""Groups of CLI commands kept out of rigc/cli.py (registered there)."""
