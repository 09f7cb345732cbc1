"""Built-in skills (registered by entry point)."""
