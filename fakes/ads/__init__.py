"""AMS/ADS server: codec, TCP transport, PLC port 851 and system service port 10000.

Layers (sans-I/O codecs first, sockets last):
- ``constants``: command ids, states, ADS/AMS codes, index groups, flags.
- ``codec``: AMS/TCP framing (``StreamDeframer``), the AMS header, command payloads 1-9.
- ``stream``: the device notification stream (command 8). ``sums``: sum-command sub-requests.
- ``entries``: symbol and data-type entries (upload, info by name), upload info.
- ``transport``: TCP accept loop, one reader and one writer thread per client, bounded queues,
  frame deadlines, idle eviction, a cap on buffered input.
- ``routes``: the route table (who is served). ``udp``: discovery and add-route on UDP 48899.
- ``server``: route checks, routing by AMS NetId and port, the runtime lock, fault hooks.
- ``plc_port`` (+ ``notifications``, ``handles``, ``plc_sums``): port 851 over a
  ``fakes.softplc.tables.PlcImage``; every size and count a request names is bounded first.
- ``system_port`` (+ ``files``): port 10000, TwinCAT states and the ADS file service.
- ``clock``: the PLC task clock. ``control``: fault injection over a fake-only AMS port.
- ``options``: the ``ads:``/``clock:`` sections of sim.yaml and their command-line overrides.
The service that composes them with a target is ``fakes.serve`` (``python -m fakes serve``).
"""
