"""The renderers behind scripts/docs_tables.py: computed tables and tables kept as data."""
