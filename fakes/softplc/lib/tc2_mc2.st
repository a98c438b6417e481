(* Tc2_MC2: the axis types, the administrative function blocks whose behaviour needs no NC
   (MC_Power, MC_Reset), as Beckhoff documents them, and (tc2_mc2_motion.st) the simple motion
   blocks on a simulated axis. The soft PLC has no NC: without motion blocks, AXIS_REF's NcToPlc
   is whatever the test or I/O map writes; a motion block makes the axis follow its own set point
   generator (the Sim* methods below, not part of Beckhoff's AXIS_REF). *)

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
VAR
    nSimJob : UDINT; (* the motion command in control of the axis, 0: none *)
    nSimJobs : UDINT; (* motion commands started so far *)
    bSimLocked : BOOL; (* MC_Stop holds the axis until its Execute falls or MC_Reset *)
END_VAR
END_FUNCTION_BLOCK

(* A motion command takes the axis over (the one before is aborted): its job number. *)
METHOD SimStart : UDINT
VAR_INPUT
    bLock : BOOL;
END_VAR
nSimJobs := nSimJobs + 1;
nSimJob := nSimJobs;
bSimLocked := bSimLocked OR bLock;
SimStart := nSimJob;
END_METHOD

METHOD SimOwner : UDINT
SimOwner := nSimJob;
END_METHOD

METHOD SimLocked : BOOL
SimLocked := bSimLocked;
END_METHOD

(* The command nJob ends (done, aborted or failed); bUnlock also ends an MC_Stop's lock. *)
METHOD SimRelease
VAR_INPUT
    nJob : UDINT;
    bUnlock : BOOL;
END_VAR
IF nSimJob = nJob THEN
    nSimJob := 0;
END_IF
IF bUnlock THEN
    bSimLocked := FALSE;
END_IF
END_METHOD

(* One task cycle of the simulated NC's set point generator. The set velocity moves towards
   fVelocity (signed), faster by at most fAccel and slower by at most fDecel per second (0: at
   once, there is no axis configuration to take defaults from); with bPosition it is also held
   to what still stops at fTarget with fDecel, and the axis stops exactly there when the target
   is within this cycle's travel. The axis follows its set point exactly (ActPos = SetPos).
   TRUE when the move is finished: at rest at fTarget, or at fVelocity. *)
METHOD SimStep : BOOL
VAR_INPUT
    bPosition : BOOL;
    fTarget : LREAL;
    fVelocity : LREAL;
    fAccel : LREAL;
    fDecel : LREAL;
END_VAR
VAR
    fDt : LREAL;
    fV : LREAL;
    fWant : LREAL;
    fRest : LREAL;
    fStep : LREAL;
END_VAR
fDt := UDINT_TO_LREAL(TwinCAT_SystemInfoVarList._TaskInfo[GETCURTASKINDEXEX()].CycleTime) * 1.0E-7;
fV := NcToPlc.SetVelo;
fWant := fVelocity;
IF bPosition THEN
    fRest := fTarget - NcToPlc.SetPos;
    IF fDecel > 0.0 THEN
        fWant := MIN(ABS(fVelocity), SQRT(2.0 * fDecel * ABS(fRest)));
    ELSE
        fWant := ABS(fVelocity);
    END_IF
    IF fRest < 0.0 THEN
        fWant := -fWant;
    END_IF
END_IF
IF ABS(fWant) > ABS(fV) AND fWant * fV >= 0.0 THEN
    fStep := fAccel * fDt;
ELSE
    fStep := fDecel * fDt;
END_IF
IF fStep > 0.0 THEN
    fWant := LIMIT(fV - fStep, fWant, fV + fStep);
END_IF
NcToPlc.SetAcc := (fWant - fV) / fDt;
IF bPosition AND ABS(fRest) <= MAX(ABS(fWant) * fDt, 1.0E-12) THEN
    NcToPlc.SetPos := fTarget;
    fWant := 0.0;
    SimStep := TRUE;
ELSE
    NcToPlc.SetPos := NcToPlc.SetPos + fWant * fDt;
    SimStep := NOT bPosition AND fWant = fVelocity;
END_IF
NcToPlc.SetVelo := fWant;
NcToPlc.ActPos := NcToPlc.SetPos;
NcToPlc.ModuloActPos := NcToPlc.SetPos;
NcToPlc.ActVelo := fWant;
NcToPlc.PosDiff := 0.0;
IF bPosition THEN
    NcToPlc.TargetPos := fTarget;
END_IF
END_METHOD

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
    Axis.SimRelease(nJob := 0, bUnlock := TRUE); (* a reset also ends MC_Stop's lock *)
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
