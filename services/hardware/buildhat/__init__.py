"""The Raspberry Pi Build HAT: its bridge's device class through the `buildhat` library, and a fake
HAT that speaks the HAT's serial text protocol on a pty with the simulated robot behind it.

References cited beside the rules in these modules:
- PROTOCOL: Raspberry Pi Ltd, "Build HAT serial protocol" (build-date 2021-10-19),
  https://datasheets.raspberrypi.com/build-hat/build-hat-serial-protocol.pdf
- LIBRARY: RaspberryPiFoundation/python-build-hat 0.9.0 (the `buildhat` package), by module and
  function, e.g. `serinterface.BuildHAT.loop`.
"""
