"""The ``sqfit`` command line (a thin layer over the library)."""
