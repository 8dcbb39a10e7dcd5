"""The sensor calibration: eq. (1) fitted from a table of temperatures and signals."""
