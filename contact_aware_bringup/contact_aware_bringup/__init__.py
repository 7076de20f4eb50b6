"""Plain-Python launchers, MCAP record and replay, and run reports."""
