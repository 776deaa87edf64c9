"""MCAP logs: channels and schemas, the writer, the reader and recovery."""
