"""Joint-space control laws."""
