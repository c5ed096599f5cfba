"""The simulator against measurements: the 2006 report's tables, `lejon calibrate`, `lejon fit`, UMBmark."""
