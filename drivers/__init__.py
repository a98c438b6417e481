"""Device clients with no application logic: the ADS target session, the ATI Net F/T."""
