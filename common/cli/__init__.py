"""The ``binpick`` command line."""
