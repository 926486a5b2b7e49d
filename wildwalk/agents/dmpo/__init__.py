"""agents/dmpo."""
