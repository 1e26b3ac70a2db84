"""Board calibration of an RGB-thermal rig: detection, solves, report, factory PiP alignment."""
