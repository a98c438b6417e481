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

VAR_GLOBAL CONSTANT
    MAX_STRING_LENGTH : UDINT := 255;
    ADSLOG_MSGTYPE_HINT : DWORD := 16#01;
    ADSLOG_MSGTYPE_WARN : DWORD := 16#02;
    ADSLOG_MSGTYPE_ERROR : DWORD := 16#04;
    ADSLOG_MSGTYPE_LOG : DWORD := 16#10;
    ADSLOG_MSGTYPE_MSGBOX : DWORD := 16#20;
    ADSLOG_MSGTYPE_RESOURCE : DWORD := 16#40;
    ADSLOG_MSGTYPE_STRING : DWORD := 16#80;
END_VAR

(* The CPU's 100 ns tick counter: the soft PLC's simulated time. *)
FUNCTION_BLOCK GETCPUCOUNTER
VAR_OUTPUT
    cpuCntLoDW : UDINT;
    cpuCntHiDW : UDINT;
END_VAR
END_FUNCTION_BLOCK

(* Windows FILETIME: 100 ns since 1601-01-01 (the simulated clock starts at 2026-01-01). *)
FUNCTION_BLOCK GETSYSTEMTIME
VAR_OUTPUT
    timeLoDW : UDINT;
    timeHiDW : UDINT;
END_VAR
END_FUNCTION_BLOCK

FUNCTION F_GetSystemTime : ULINT
END_FUNCTION

(* Messages to the TwinCAT logger; the soft PLC keeps them in library_state('Tc2_System')['log']. *)
FUNCTION ADSLOGSTR : DINT
VAR_INPUT
    msgCtrlMask : DWORD;
    msgFmtStr : T_MaxString;
    strArg : T_MaxString;
END_VAR
END_FUNCTION

FUNCTION ADSLOGDINT : DINT
VAR_INPUT
    msgCtrlMask : DWORD;
    msgFmtStr : T_MaxString;
    dintArg : DINT;
END_VAR
END_FUNCTION

FUNCTION ADSLOGLREAL : DINT
VAR_INPUT
    msgCtrlMask : DWORD;
    msgFmtStr : T_MaxString;
    lrealArg : LREAL;
END_VAR
END_FUNCTION
