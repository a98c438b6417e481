(* Tc2_MC2's simple motion blocks as PLCopen and Beckhoff document their state machines, on the
   simulated axis of AXIS_REF (SimStep: an ideal set point generator, one step per call, so a
   block is called once per task cycle as on a real NC). A rising Execute starts the command;
   it aborts the axis' running command (that block then reports CommandAborted), unless MC_Stop
   holds the axis. Done/InVelocity, CommandAborted and Error stay set while Execute is TRUE and
   for one call after the command ended when Execute is already FALSE. Only BufferMode
   MC_Aborting exists; no Jerk limit (accepted, not applied); 0 for Acceleration/Deceleration
   means no ramp (there is no axis configuration to take its defaults from).
   ErrorIDs (NC-PLC errors): 16#4B01 the axis cannot be started (not enabled, in error, locked
   by MC_Stop), 16#4B05 command not permitted (a BufferMode other than MC_Aborting, motion in no
   direction), 16#4B06 parameter incorrect (Velocity <= 0, negative dynamics); an axis error
   during the move ends it with the axis' ErrorCode. *)

(* 0 when the axis takes a new command with these dynamics, else the ErrorID. *)
FUNCTION MC_SimCheck : UDINT
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR_INPUT
    fVelocity : LREAL;
    fAccel : LREAL;
    fDecel : LREAL;
    eBufferMode : MC_BufferMode;
    bNeedsVelocity : BOOL;
END_VAR
Axis.ReadStatus();
IF NOT Axis.Status.Operational OR Axis.Status.Error OR Axis.SimLocked() THEN
    MC_SimCheck := 16#4B01;
ELSIF eBufferMode <> MC_Aborting THEN
    MC_SimCheck := 16#4B05;
ELSIF (bNeedsVelocity AND fVelocity <= 0.0) OR fAccel < 0.0 OR fDecel < 0.0 THEN
    MC_SimCheck := 16#4B06;
ELSE
    MC_SimCheck := 0;
END_IF
END_FUNCTION

(* 0 while the axis can go on with the command, else the ErrorID that ends it. *)
FUNCTION MC_SimFault : UDINT
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
Axis.ReadStatus();
IF Axis.Status.Error THEN
    MC_SimFault := Axis.Status.ErrorID;
ELSIF NOT Axis.Status.Operational THEN
    MC_SimFault := 16#4B01;
ELSE
    MC_SimFault := 0;
END_IF
END_FUNCTION

(* MC_MoveAbsolute and MC_MoveRelative: to Position, or by it from where the command starts *)
FUNCTION_BLOCK MC_SimMove
VAR_INPUT
    Execute : BOOL;
    Position : LREAL;
    Velocity : LREAL;
    Acceleration : LREAL;
    Deceleration : LREAL;
    BufferMode : MC_BufferMode;
    bRelative : BOOL;
END_VAR
VAR_OUTPUT
    Done : BOOL;
    Busy : BOOL;
    Active : BOOL;
    CommandAborted : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    fbEdge : R_TRIG;
    nJob : UDINT;
    fTarget : LREAL;
    fVelocity : LREAL;
    fAccel : LREAL;
    fDecel : LREAL;
END_VAR
fbEdge(CLK := Execute);
IF fbEdge.Q THEN
    Done := FALSE;
    CommandAborted := FALSE;
    ErrorID := MC_SimCheck(Axis := Axis, fVelocity := Velocity, fAccel := Acceleration,
                           fDecel := Deceleration, eBufferMode := BufferMode, bNeedsVelocity := TRUE);
    Error := ErrorID <> 0;
    Busy := NOT Error;
    Active := Busy;
    IF Busy THEN
        nJob := Axis.SimStart(bLock := FALSE);
        fTarget := Position;
        IF bRelative THEN
            fTarget := Axis.NcToPlc.SetPos + Position;
        END_IF
        fVelocity := Velocity;
        fAccel := Acceleration;
        fDecel := Deceleration;
    END_IF
ELSIF Busy THEN
    IF Axis.SimOwner() <> nJob THEN
        CommandAborted := TRUE;
    ELSE
        ErrorID := MC_SimFault(Axis := Axis);
        Error := ErrorID <> 0;
        IF NOT Error THEN
            Done := Axis.SimStep(bPosition := TRUE, fTarget := fTarget, fVelocity := fVelocity,
                                 fAccel := fAccel, fDecel := fDecel);
        END_IF
        IF Done OR Error THEN
            Axis.SimRelease(nJob := nJob, bUnlock := FALSE);
        END_IF
    END_IF
    Busy := NOT (Done OR Error OR CommandAborted);
    Active := Busy;
ELSIF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
    Error := FALSE;
    ErrorID := 0;
END_IF
END_FUNCTION_BLOCK

FUNCTION_BLOCK MC_MoveAbsolute
VAR_INPUT
    Execute : BOOL;
    Position : LREAL;
    Velocity : LREAL;
    Acceleration : LREAL;
    Deceleration : LREAL;
    Jerk : LREAL;
    BufferMode : MC_BufferMode;
END_VAR
VAR_OUTPUT
    Done : BOOL;
    Busy : BOOL;
    Active : BOOL;
    CommandAborted : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    fbMove : MC_SimMove;
END_VAR
fbMove(Execute := Execute, Position := Position, Velocity := Velocity, Acceleration := Acceleration,
       Deceleration := Deceleration, BufferMode := BufferMode, bRelative := FALSE, Axis := Axis);
Done := fbMove.Done;
Busy := fbMove.Busy;
Active := fbMove.Active;
CommandAborted := fbMove.CommandAborted;
Error := fbMove.Error;
ErrorID := fbMove.ErrorID;
END_FUNCTION_BLOCK

FUNCTION_BLOCK MC_MoveRelative
VAR_INPUT
    Execute : BOOL;
    Distance : LREAL;
    Velocity : LREAL;
    Acceleration : LREAL;
    Deceleration : LREAL;
    Jerk : LREAL;
    BufferMode : MC_BufferMode;
END_VAR
VAR_OUTPUT
    Done : BOOL;
    Busy : BOOL;
    Active : BOOL;
    CommandAborted : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    fbMove : MC_SimMove;
END_VAR
fbMove(Execute := Execute, Position := Distance, Velocity := Velocity, Acceleration := Acceleration,
       Deceleration := Deceleration, BufferMode := BufferMode, bRelative := TRUE, Axis := Axis);
Done := fbMove.Done;
Busy := fbMove.Busy;
Active := fbMove.Active;
CommandAborted := fbMove.CommandAborted;
Error := fbMove.Error;
ErrorID := fbMove.ErrorID;
END_FUNCTION_BLOCK

FUNCTION_BLOCK MC_MoveVelocity
VAR_INPUT
    Execute : BOOL;
    Velocity : LREAL;
    Acceleration : LREAL;
    Deceleration : LREAL;
    Jerk : LREAL;
    Direction : MC_Direction := MC_Positive_Direction;
    BufferMode : MC_BufferMode;
END_VAR
VAR_OUTPUT
    InVelocity : BOOL;
    Busy : BOOL;
    Active : BOOL;
    CommandAborted : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    fbEdge : R_TRIG;
    nJob : UDINT;
    fVelocity : LREAL;
    fAccel : LREAL;
    fDecel : LREAL;
END_VAR
(* busy until another command takes the axis over: the velocity is held *)
fbEdge(CLK := Execute);
IF fbEdge.Q THEN
    InVelocity := FALSE;
    CommandAborted := FALSE;
    ErrorID := MC_SimCheck(Axis := Axis, fVelocity := Velocity, fAccel := Acceleration,
                           fDecel := Deceleration, eBufferMode := BufferMode, bNeedsVelocity := TRUE);
    IF ErrorID = 0 AND Direction <> MC_Positive_Direction AND Direction <> MC_Negative_Direction THEN
        ErrorID := 16#4B05;
    END_IF
    Error := ErrorID <> 0;
    Busy := NOT Error;
    Active := Busy;
    IF Busy THEN
        nJob := Axis.SimStart(bLock := FALSE);
        fVelocity := Velocity;
        IF Direction = MC_Negative_Direction THEN
            fVelocity := -Velocity;
        END_IF
        fAccel := Acceleration;
        fDecel := Deceleration;
    END_IF
ELSIF Busy THEN
    IF Axis.SimOwner() <> nJob THEN
        CommandAborted := TRUE;
        InVelocity := FALSE;
    ELSE
        ErrorID := MC_SimFault(Axis := Axis);
        Error := ErrorID <> 0;
        IF Error THEN
            InVelocity := FALSE;
            Axis.SimRelease(nJob := nJob, bUnlock := FALSE);
        ELSE
            InVelocity := Axis.SimStep(bPosition := FALSE, fTarget := 0.0, fVelocity := fVelocity,
                                       fAccel := fAccel, fDecel := fDecel);
        END_IF
    END_IF
    Busy := NOT (Error OR CommandAborted);
    Active := Busy;
ELSIF NOT Execute THEN
    InVelocity := FALSE;
    CommandAborted := FALSE;
    Error := FALSE;
    ErrorID := 0;
END_IF
END_FUNCTION_BLOCK

(* Decelerates to standstill; the axis takes new commands at once (MC_Stop locks it). *)
FUNCTION_BLOCK MC_Halt
VAR_INPUT
    Execute : BOOL;
    Deceleration : LREAL;
    Jerk : LREAL;
    BufferMode : MC_BufferMode;
END_VAR
VAR_OUTPUT
    Done : BOOL;
    Busy : BOOL;
    Active : BOOL;
    CommandAborted : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    fbEdge : R_TRIG;
    nJob : UDINT;
    fDecel : LREAL;
END_VAR
fbEdge(CLK := Execute);
IF fbEdge.Q THEN
    Done := FALSE;
    CommandAborted := FALSE;
    ErrorID := MC_SimCheck(Axis := Axis, fVelocity := 0.0, fAccel := 0.0,
                           fDecel := Deceleration, eBufferMode := BufferMode, bNeedsVelocity := FALSE);
    Error := ErrorID <> 0;
    Busy := NOT Error;
    Active := Busy;
    IF Busy THEN
        nJob := Axis.SimStart(bLock := FALSE);
        fDecel := Deceleration;
    END_IF
ELSIF Busy THEN
    IF Axis.SimOwner() <> nJob THEN
        CommandAborted := TRUE;
    ELSE
        ErrorID := MC_SimFault(Axis := Axis);
        Error := ErrorID <> 0;
        IF NOT Error THEN
            Done := Axis.SimStep(bPosition := FALSE, fTarget := 0.0, fVelocity := 0.0,
                                 fAccel := 0.0, fDecel := fDecel);
        END_IF
        IF Done OR Error THEN
            Axis.SimRelease(nJob := nJob, bUnlock := FALSE);
        END_IF
    END_IF
    Busy := NOT (Done OR Error OR CommandAborted);
    Active := Busy;
ELSIF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
    Error := FALSE;
    ErrorID := 0;
END_IF
END_FUNCTION_BLOCK

(* Decelerates to standstill and locks the axis against other motion commands until Execute
   falls after the stop (Busy until then) or MC_Reset. It starts on an enabled axis whatever
   runs, also on one another MC_Stop holds. *)
FUNCTION_BLOCK MC_Stop
VAR_INPUT
    Execute : BOOL;
    Deceleration : LREAL;
    Jerk : LREAL;
END_VAR
VAR_OUTPUT
    Done : BOOL;
    Busy : BOOL;
    Active : BOOL;
    CommandAborted : BOOL;
    Error : BOOL;
    ErrorID : UDINT;
END_VAR
VAR_IN_OUT
    Axis : AXIS_REF;
END_VAR
VAR
    fbEdge : R_TRIG;
    nJob : UDINT;
    fDecel : LREAL;
END_VAR
fbEdge(CLK := Execute);
IF fbEdge.Q THEN
    Done := FALSE;
    CommandAborted := FALSE;
    Axis.ReadStatus();
    ErrorID := 0;
    IF NOT Axis.Status.Operational OR Axis.Status.Error THEN
        ErrorID := 16#4B01;
    ELSIF Deceleration < 0.0 THEN
        ErrorID := 16#4B06;
    END_IF
    Error := ErrorID <> 0;
    Busy := NOT Error;
    Active := Busy;
    IF Busy THEN
        nJob := Axis.SimStart(bLock := TRUE);
        fDecel := Deceleration;
    END_IF
ELSIF Busy THEN
    IF Axis.SimOwner() <> nJob AND NOT Done THEN
        CommandAborted := TRUE; (* another MC_Stop, or MC_Reset *)
    ELSIF NOT Done THEN
        ErrorID := MC_SimFault(Axis := Axis);
        Error := ErrorID <> 0;
        IF NOT Error THEN
            Done := Axis.SimStep(bPosition := FALSE, fTarget := 0.0, fVelocity := 0.0,
                                 fAccel := 0.0, fDecel := fDecel);
        END_IF
    END_IF
    IF CommandAborted OR Error OR (Done AND NOT Execute) THEN
        Axis.SimRelease(nJob := nJob, bUnlock := Axis.SimOwner() = nJob OR NOT CommandAborted);
        Busy := FALSE;
    END_IF
    Active := Busy AND NOT Done;
ELSIF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
    Error := FALSE;
    ErrorID := 0;
END_IF
END_FUNCTION_BLOCK
