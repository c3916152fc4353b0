"""strobenet package."""
