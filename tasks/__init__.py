"""Task objects: safety, tracking and optimization tasks for taskctl stacks."""
