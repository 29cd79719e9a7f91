"""The `affnas` command line: one entry point over the search space, the worker and the server."""
