"""The command line (``reachgrasp``), problem files, ``reproduce`` and the package's front."""
