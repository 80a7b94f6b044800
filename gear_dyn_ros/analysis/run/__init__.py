"""Analysis of one recorded run: the full-rate block (``analyze``) or a compact recording."""
