# I/O map of the cell's PLC program: plant signal -> PLC process image variable.
# Like TwinCAT's links of %I*/%Q* variables to EtherCAT and EtherNet/IP channels: plant outputs
# (drive TxPDOs, the F/T input assembly, the E-stop chain) feed %I* variables; %Q* variables
# (drive RxPDOs) feed the plant's inputs. Signals: ft.<fx|fy|fz|tx|ty|tz|status|sample_counter>,
# axis<1..3>.<statusword|mode_display|position|velocity|error_code> (to the PLC),
# axis<1..3>.<controlword|mode_of_operation|target_velocity> (from the PLC), estop_ok.
links:
  - {plant: ft.fx, plc: GVL_IO.stFtIn.nFx}
  - {plant: ft.fy, plc: GVL_IO.stFtIn.nFy}
  - {plant: ft.fz, plc: GVL_IO.stFtIn.nFz}
  - {plant: ft.tx, plc: GVL_IO.stFtIn.nTx}
  - {plant: ft.ty, plc: GVL_IO.stFtIn.nTy}
  - {plant: ft.tz, plc: GVL_IO.stFtIn.nTz}
  - {plant: ft.status, plc: GVL_IO.stFtIn.nStatus}
  - {plant: ft.sample_counter, plc: GVL_IO.stFtIn.nSampleCounter}
  - {plant: axis1.statusword, plc: 'GVL_IO.aAxisIn[1].nStatusword'}
  - {plant: axis1.mode_display, plc: 'GVL_IO.aAxisIn[1].nModeDisplay'}
  - {plant: axis1.position, plc: 'GVL_IO.aAxisIn[1].nPosition'}
  - {plant: axis1.velocity, plc: 'GVL_IO.aAxisIn[1].nVelocity'}
  - {plant: axis1.error_code, plc: 'GVL_IO.aAxisIn[1].nErrorCode'}
  - {plant: axis1.controlword, plc: 'GVL_IO.aAxisOut[1].nControlword'}
  - {plant: axis1.mode_of_operation, plc: 'GVL_IO.aAxisOut[1].nModeOfOperation'}
  - {plant: axis1.target_velocity, plc: 'GVL_IO.aAxisOut[1].nTargetVelocity'}
  - {plant: axis2.statusword, plc: 'GVL_IO.aAxisIn[2].nStatusword'}
  - {plant: axis2.mode_display, plc: 'GVL_IO.aAxisIn[2].nModeDisplay'}
  - {plant: axis2.position, plc: 'GVL_IO.aAxisIn[2].nPosition'}
  - {plant: axis2.velocity, plc: 'GVL_IO.aAxisIn[2].nVelocity'}
  - {plant: axis2.error_code, plc: 'GVL_IO.aAxisIn[2].nErrorCode'}
  - {plant: axis2.controlword, plc: 'GVL_IO.aAxisOut[2].nControlword'}
  - {plant: axis2.mode_of_operation, plc: 'GVL_IO.aAxisOut[2].nModeOfOperation'}
  - {plant: axis2.target_velocity, plc: 'GVL_IO.aAxisOut[2].nTargetVelocity'}
  - {plant: axis3.statusword, plc: 'GVL_IO.aAxisIn[3].nStatusword'}
  - {plant: axis3.mode_display, plc: 'GVL_IO.aAxisIn[3].nModeDisplay'}
  - {plant: axis3.position, plc: 'GVL_IO.aAxisIn[3].nPosition'}
  - {plant: axis3.velocity, plc: 'GVL_IO.aAxisIn[3].nVelocity'}
  - {plant: axis3.error_code, plc: 'GVL_IO.aAxisIn[3].nErrorCode'}
  - {plant: axis3.controlword, plc: 'GVL_IO.aAxisOut[3].nControlword'}
  - {plant: axis3.mode_of_operation, plc: 'GVL_IO.aAxisOut[3].nModeOfOperation'}
  - {plant: axis3.target_velocity, plc: 'GVL_IO.aAxisOut[3].nTargetVelocity'}
  - {plant: estop_ok, plc: GVL_IO.bEStopOk}
