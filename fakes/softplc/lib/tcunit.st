(* TcUnit-compatible unit test library for the soft PLC.

   Declares the subset of TcUnit (www.tcunit.org) that the cell's ST tests use, with the same names
   and parameters, so the same test suites build on TwinCAT against the real TcUnit library:
   test suites are FUNCTION_BLOCKs that EXTEND FB_TestSuite; a test is started with TEST('name'),
   checks with the Assert methods and ends with TEST_FINISHED() (possibly cycles later); a
   PROGRAM calls TcUnit.RUN() every cycle. The bodies are Python (fakes/softplc/tcunit.py).
*)
FUNCTION_BLOCK FB_TestSuite
END_FUNCTION_BLOCK

METHOD AssertEquals_LREAL
VAR_INPUT
    Expected : LREAL;
    Actual : LREAL;
    Delta : LREAL;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_REAL
VAR_INPUT
    Expected : REAL;
    Actual : REAL;
    Delta : REAL;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_DINT
VAR_INPUT
    Expected : DINT;
    Actual : DINT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_INT
VAR_INPUT
    Expected : INT;
    Actual : INT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_SINT
VAR_INPUT
    Expected : SINT;
    Actual : SINT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_LINT
VAR_INPUT
    Expected : LINT;
    Actual : LINT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_UDINT
VAR_INPUT
    Expected : UDINT;
    Actual : UDINT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_UINT
VAR_INPUT
    Expected : UINT;
    Actual : UINT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_USINT
VAR_INPUT
    Expected : USINT;
    Actual : USINT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_ULINT
VAR_INPUT
    Expected : ULINT;
    Actual : ULINT;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_BYTE
VAR_INPUT
    Expected : BYTE;
    Actual : BYTE;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_WORD
VAR_INPUT
    Expected : WORD;
    Actual : WORD;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_DWORD
VAR_INPUT
    Expected : DWORD;
    Actual : DWORD;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_LWORD
VAR_INPUT
    Expected : LWORD;
    Actual : LWORD;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_BOOL
VAR_INPUT
    Expected : BOOL;
    Actual : BOOL;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_TIME
VAR_INPUT
    Expected : TIME;
    Actual : TIME;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_LTIME
VAR_INPUT
    Expected : LTIME;
    Actual : LTIME;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals_STRING
VAR_INPUT
    Expected : STRING(255);
    Actual : STRING(255);
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertEquals
VAR_INPUT
    Expected : ANY;
    Actual : ANY;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertTrue
VAR_INPUT
    Condition : BOOL;
    Message : STRING(255);
END_VAR
END_METHOD

METHOD AssertFalse
VAR_INPUT
    Condition : BOOL;
    Message : STRING(255);
END_VAR
END_METHOD

FUNCTION TEST : BOOL
VAR_INPUT
    TestName : STRING(255);
END_VAR
END_FUNCTION

FUNCTION TEST_ORDERED : BOOL
VAR_INPUT
    TestName : STRING(255);
END_VAR
END_FUNCTION

FUNCTION TEST_FINISHED : BOOL
END_FUNCTION

FUNCTION TEST_FINISHED_NAMED : BOOL
VAR_INPUT
    TestName : STRING(255);
END_VAR
END_FUNCTION

FUNCTION IS_TEST_FINISHED : BOOL
VAR_INPUT
    TestName : STRING(255);
END_VAR
END_FUNCTION

FUNCTION RUN : BOOL
END_FUNCTION

FUNCTION RUN_IN_SEQUENCE : BOOL
END_FUNCTION
