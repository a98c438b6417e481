(* Tc2_System: the task information TwinCAT code uses to time itself. The runtime fills
   TwinCAT_SystemInfoVarList._TaskInfo[i] before each cycle of task i. *)

TYPE PlcTaskSystemInfo :
STRUCT
    ObjId : UDINT;
    CycleTime : UDINT; (* 100 ns units *)
    Priority : UINT;
    AdsPort : UINT;
    CycleCount : UDINT;
    DcTaskTime : LINT;
    LastExecTime : UDINT;
    FirstCycle : BOOL;
    CycleTimeExceeded : BOOL;
    InCallAfterOutputUpdate : BOOL;
    RTViolation : BOOL;
    TaskName : STRING(63);
END_STRUCT
END_TYPE

TYPE PlcAppSystemInfo :
STRUCT
    ObjId : UDINT;
    TaskCnt : UDINT;
    OnlineChangeCnt : UDINT;
    Flags : DWORD;
    AdsPort : UINT;
    BootDataLoaded : BOOL;
    OldBootData : BOOL;
    AppTimestamp : DT;
    KeepOutputsOnBP : BOOL;
    ShutdownInProgress : BOOL;
    LicensesPending : BOOL;
    BSODOccured : BOOL;
    LoggedIn : BOOL;
    AppName : STRING(63);
    ProjectName : STRING(63);
END_STRUCT
END_TYPE

FUNCTION GETCURTASKINDEXEX : DINT
END_FUNCTION

FUNCTION_BLOCK GETCURTASKINDEX
VAR_OUTPUT
    index : BYTE;
END_VAR
index := DINT_TO_BYTE(GETCURTASKINDEXEX());
END_FUNCTION_BLOCK

(* Common types of Tc2_System. *)
TYPE T_MaxString : STRING(255); END_TYPE
TYPE T_AmsNetId : STRING(23); END_TYPE
TYPE T_AmsPort : UINT; END_TYPE
TYPE T_IPv4Addr : STRING(15); END_TYPE
TYPE T_AmsNetIdArr : ARRAY[0..5] OF BYTE; END_TYPE
