"""Loaders for real datasets (into h2r formats)."""
