"""The command-line apps ``sedift-data`` and ``sedift`` (installed as ``sedift_cli``)."""
