"""AMS/ADS server: codec, TCP transport, PLC port 851 and system service port 10000."""
