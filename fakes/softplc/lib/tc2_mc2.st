(* Tc2_MC2: the axis types and the two administrative function blocks whose behaviour needs no
   NC (MC_Power, MC_Reset), as Beckhoff documents them. The soft PLC has no NC axes: AXIS_REF's
   NcToPlc is whatever the test or I/O map writes; the motion FBs (MC_MoveAbsolute, ...) are not
   provided, and a project that uses them fails to load naming Tc2_MC2. *)

TYPE MC_Direction :
(
    MC_Positive_Direction := 1,
    MC_Shortest_Way := 2,
    MC_Negative_Direction := 3,
    MC_Current_Direction := 4,
    MC_Undefined_Direction := 128
);
END_TYPE

TYPE MC_BufferMode :
(
    MC_Aborting := 0,
    MC_Buffered := 1,
    MC_BlendingLow := 2,
    MC_BlendingPrevious := 3,
    MC_BlendingNext := 4,
    MC_BlendingHigh := 5
);
END_TYPE

TYPE NCTOPLC_AXIS_REF :
STRUCT
    StateDWord : DWORD;
    ErrorCode : UDINT;
    AxisState : UDINT;
    AxisModeConfirmation : UDINT;
    HomingState : UDINT;
    CoupleState : UDINT;
    AxisId : UDINT;
    OpModeDWord : DWORD;
    ActPos : LREAL;
    ModuloActPos : LREAL;
    ActVelo : LREAL;
    PosDiff : LREAL;
    SetPos : LREAL;
    SetVelo : LREAL;
    SetAcc : LREAL;
    TargetPos : LREAL;
END_STRUCT
END_TYPE

TYPE PLCTONC_AXIS_REF :
STRUCT
    ControlDWord : DWORD; (* bit 0 enable, bit 1 feed forward, bit 2 feed backward *)
    Override : UDINT; (* 0..1 000 000 = 0..100 % *)
    AxisModeRequest : UDINT;
    AxisModeDWord : DWORD;
    AxisModeLReal : LREAL;
    PositionCorrection : LREAL;
END_STRUCT
END_TYPE

TYPE ST_AxisStatus :
STRUCT
    UpdateTaskIndex : BYTE;
    CycleCounter : UDINT;
    Error : BOOL;
    ErrorID : UDINT;
    Disabled : BOOL;
    Stopping : BOOL;
    StandStill : BOOL;
    DiscreteMotion : BOOL;
    ContinuousMotion : BOOL;
    Homing : BOOL;
    Operational : BOOL;
    ControlLoopClosed : BOOL;
    HasJob : BOOL;
    Homed : BOOL;
    Moving : BOOL;
    PositiveDirection : BOOL;
    NegativeDirection : BOOL;
    NotMoving : BOOL;
END_STRUCT
END_TYPE

FUNCTION_BLOCK AXIS_REF
VAR_INPUT
    PlcToNc AT %Q* : PLCTONC_AXIS_REF;
END_VAR
VAR_OUTPUT
    NcToPlc AT %I* : NCTOPLC_AXIS_REF;
    Status : ST_AxisStatus;
END_VAR
END_FUNCTION_BLOCK

(* Status from NcToPlc as ReadStatus documents it: error from ErrorCode, enable (StateDWord bit 0),
   in motion from ActVelo. *)
METHOD ReadStatus
Status.CycleCounter := Status.CycleCounter + 1;
Status.ErrorID := NcToPlc.ErrorCode;
Status.Error := NcToPlc.ErrorCode <> 0;
Status.Operational := (NcToPlc.StateDWord AND 16#1) <> 0;
Status.Disabled := NOT Status.Operational;
Status.Moving := NcToPlc.ActVelo <> 0.0;
Status.NotMoving := NOT Status.Moving;
Status.StandStill := Status.Operational AND NOT Status.Moving AND NOT Status.Error;
Status.PositiveDirection := NcToPlc.ActVelo > 0.0;
Status.NegativeDirection := NcToPlc.ActVelo < 0.0;
END_METHOD

FUNCTION_BLOCK MC_Power
VAR_INPUT
    Enable : BOOL;
    Enable_Positive : BOOL;
    Enable_Negative : BOOL;
    Override : LREAL := 100.0; (* % *)
    BufferMode : MC_BufferMode;
END_VAR
VAR_OUTPUT
    Status : BOOL;
    Busy : BOOL;
    Active : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    nControl : DWORD;
END_VAR
(* the enables go to the axis every call; Status once the axis reports itself enabled *)
nControl := 0;
IF Enable THEN
    nControl := nControl OR 16#1;
END_IF
IF Enable AND Enable_Positive THEN
    nControl := nControl OR 16#2;
END_IF
IF Enable AND Enable_Negative THEN
    nControl := nControl OR 16#4;
END_IF
Axis.PlcToNc.ControlDWord := nControl;
Axis.PlcToNc.Override := LREAL_TO_UDINT(LIMIT(0.0, Override, 100.0) * 10000.0);
Axis.ReadStatus();
Error := Axis.Status.Error;
ErrorID := Axis.Status.ErrorID;
Status := Enable AND Axis.Status.Operational AND NOT Error;
Busy := Enable;
Active := Enable;
END_FUNCTION_BLOCK

FUNCTION_BLOCK MC_Reset
VAR_INPUT
    Execute : BOOL;
END_VAR
VAR_OUTPUT
    Done : BOOL;
    Busy : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    fbEdge : R_TRIG;
END_VAR
(* a rising Execute clears the axis error; Done (one call later) while Execute stays TRUE *)
fbEdge(CLK := Execute);
IF fbEdge.Q THEN
    Axis.NcToPlc.ErrorCode := 0;
    Axis.ReadStatus();
    Busy := TRUE;
    Done := FALSE;
ELSIF Busy THEN
    Busy := FALSE;
    Done := TRUE;
ELSIF NOT Execute THEN
    Done := FALSE;
END_IF
END_FUNCTION_BLOCK
