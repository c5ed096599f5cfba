"""`lejon bench`: how fast and how far the system goes on this machine, beside zenoh's own limit.

One module per benchmark (loop, submit, lockstep, batch, fleet); each returns plain figures that
the CLI prints or dumps as JSON. Benchmarks measure, they never assert a speed.
"""
