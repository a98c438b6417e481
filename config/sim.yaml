# The simulated cell that "python -m fakes serve" composes: soft PLC + plant + I/O map + clock
# + ADS server. Names resolve under this file's directory (plants/, scenarios/); paths are
# relative to it.
plant: paper-cell               # plants/paper-cell.yaml
scenario: nominal               # scenarios/nominal.yaml
plc_project: ../plc/CellCtl/CellPlc/CellPlc.plcproj
plc_tasks: PlcTask              # tasks the cell runs (TestTask, the ST unit tests, stays off)
io_map: io/cellctl.yaml         # links of the plant to GVL_IO (like TwinCAT's I/O links)
ads:                            # the ADS server's section (validated by the service)
  host: 127.0.0.1               # another address also needs serve --allow-remote
  port: 48898
  net_id: 127.0.0.1.1.1
  udp_port: 48899               # discovery and add-route (credentials: CELLCTL_SIM_ROUTE_USER
                                # and CELLCTL_SIM_ROUTE_PASSWORD in the environment); off: none
  routes: []                    # none: loopback clients only; with routes, only the listed:
                                #   - {name: engineering-pc, net_id: 192.168.1.20.1.1, host: 192.168.1.20}
  # files: ../out/sim-target     # behind the ADS file service; files/boot is the boot folder the
                                # target boots and `cellctl deploy` replaces (default: a temp
                                # dir per run; serve --files DIR overrides)
clock:                          # the service's clock (validated by the service)
  speed: realtime               # realtime | N (accelerated) | max
