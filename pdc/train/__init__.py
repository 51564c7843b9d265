"""The training stages' library side: one module per stage, resuming and provenance."""
