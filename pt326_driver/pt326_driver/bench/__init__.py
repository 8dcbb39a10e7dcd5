"""The bench: the DAQ backends (simulated plant, USB-1208FS), the driver's loop and its
interlocks, eq. (1)'s conversion, and the ``driver`` and ``calibration`` nodes."""
