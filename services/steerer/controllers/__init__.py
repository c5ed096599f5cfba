"""The drift controllers: the 2006 report's (`drift`) and ours (`lejon`, compiled in `lejon_kernel`)."""
