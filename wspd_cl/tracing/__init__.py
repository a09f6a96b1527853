"""What the methods shade from: the scene's buffers on a device (and the build variant they
need), batch ray queries against them, the VPLs from light paths and the G-buffer of gather
points."""
