"""The `lejon` command line."""
