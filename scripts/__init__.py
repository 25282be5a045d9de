"""Figure, validation and benchmark-support scripts (run them as files; see README)."""
