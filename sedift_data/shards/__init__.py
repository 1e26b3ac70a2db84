"""HDF5 shards: schema v1, atomic writer, lazy multi-shard reader, manifest, verify, describe.

See docs/shards.md for the format. Public names are re-exported from :mod:`sedift_data`.
"""
