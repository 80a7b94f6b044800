"""Command-line executables: one small ``main()`` per executable named in ``setup.py``."""
