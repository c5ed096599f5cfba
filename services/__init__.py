"""The daemons of lejON on a bus (drive-model, steerer, rcx-sim, web; `daemon` runs them) and the
lab tools beside them (harness, evaluation, calibration, bench), and the `lejon` CLI."""
