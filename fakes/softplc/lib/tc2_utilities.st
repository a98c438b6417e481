(* Tc2_Utilities: the commonly used string, number-text and time functions (bodies in Python,
   fakes/softplc/stdlibs.py, following Beckhoff's documentation). *)

TYPE TIMESTRUCT :
STRUCT
    wYear : WORD;
    wMonth : WORD;
    wDayOfWeek : WORD;
    wDay : WORD;
    wHour : WORD;
    wMinute : WORD;
    wSecond : WORD;
    wMilliseconds : WORD;
END_STRUCT
END_TYPE

FUNCTION F_ToLCase : T_MaxString
VAR_INPUT
    in : T_MaxString;
END_VAR
END_FUNCTION

FUNCTION F_ToUCase : T_MaxString
VAR_INPUT
    in : T_MaxString;
END_VAR
END_FUNCTION

FUNCTION F_LTrim : T_MaxString
VAR_INPUT
    in : T_MaxString;
END_VAR
END_FUNCTION

FUNCTION F_RTrim : T_MaxString
VAR_INPUT
    in : T_MaxString;
END_VAR
END_FUNCTION

FUNCTION BYTE_TO_HEXSTR : T_MaxString
VAR_INPUT
    in : BYTE;
    iPrecision : INT;
    bLoCase : BOOL;
END_VAR
END_FUNCTION

FUNCTION WORD_TO_HEXSTR : T_MaxString
VAR_INPUT
    in : WORD;
    iPrecision : INT;
    bLoCase : BOOL;
END_VAR
END_FUNCTION

FUNCTION DWORD_TO_HEXSTR : T_MaxString
VAR_INPUT
    in : DWORD;
    iPrecision : INT;
    bLoCase : BOOL;
END_VAR
END_FUNCTION

FUNCTION DWORD_TO_DECSTR : T_MaxString
VAR_INPUT
    in : DWORD;
    iPrecision : INT;
END_VAR
END_FUNCTION

FUNCTION DWORD_TO_BINSTR : T_MaxString
VAR_INPUT
    in : DWORD;
    iPrecision : INT;
END_VAR
END_FUNCTION

FUNCTION LREAL_TO_FMTSTR : T_MaxString
VAR_INPUT
    in : LREAL;
    iPrecision : INT;
    bRound : BOOL;
END_VAR
END_FUNCTION

(* 'YYYY-MM-DD-hh:mm:ss.xxx' *)
FUNCTION SYSTEMTIME_TO_STRING : STRING(24)
VAR_INPUT
    in : TIMESTRUCT;
END_VAR
END_FUNCTION
