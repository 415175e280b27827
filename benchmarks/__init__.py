"""The tracker's benchmark: our tracker and the anchors a user would pick instead, scored alike."""
