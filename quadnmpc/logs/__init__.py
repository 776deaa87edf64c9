"""MCAP logs: channels and schemas (schema), the file (mcap_file), the writer, the reader and recovery."""
