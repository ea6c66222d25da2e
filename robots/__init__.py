"""Robot models shipped with taskctl."""
