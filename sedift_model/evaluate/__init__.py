"""Evaluation of Se-DIFT predictions: the paper's L1 table and intermodal feature matching."""
