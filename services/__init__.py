"""The services of lejON on a bus (drive-model, steerer, rcx-sim), the runner and the CLI."""
