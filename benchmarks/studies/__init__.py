"""Studies: how good the plans are, measured against the picture, the motion's bounds and peers."""
