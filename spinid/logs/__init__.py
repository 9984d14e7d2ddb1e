"""Flight logs: readers, topic profiles, the canonical flight table and its derivatives."""
