"""Built-in planners (registered by entry point)."""
