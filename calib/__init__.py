"""Rig files (JSON) shipped with sedift, found by name (``--rig flir-one-pro``).

Installed as the package ``sedift_calib`` so that ``importlib.resources`` finds the files from a
wheel as well as from a checkout.
"""
