<#
.SYNOPSIS
    Builds plc/CellCtl.sln with TwinCAT XAE (Automation Interface) and exports the boot project
    plus its manifest (cellctl-boot.json), ready for `cellctl deploy BOOT_DIR`.

.DESCRIPTION
    Windows only, with TwinCAT 3.1 XAE installed. Steps, each failing the script with a message:
      1. read the project version (GVL_Ads.sVersion) from the plc/ sources;
      2. open the solution in a hidden XAE shell (COM, ProgId -ProgId);
      3. if the system has a test task (TIRT^TestTask, calling PRG_Tests), disable it unless
         -WithTests: the boot project that runs the cell carries no TcUnit run;
      4. build the solution; any error of the error list fails the build, printed as
         FILE(LINE): MESSAGE;
      5. generate the PLC boot project (autostart) and copy the target's boot folder
         ($env:TWINCAT3DIR\Boot for the local target) to -OutDir;
      6. write -OutDir\cellctl-boot.json in the format of cellctl/bootproject.py:
         {format: "cellctl-boot/1", project, project_version, created_utc, tool,
          files: [{path (relative, "/"-separated), size, sha256 (lower-case hex)}]}.
    The solution is closed without saving, so the project files in git never change.
    The Linux side (cellctl/bootproject.py) verifies the same manifest before a deploy.

.EXAMPLE
    powershell -ExecutionPolicy Bypass -File scripts\build_boot.ps1 -OutDir out\boot
#>
[CmdletBinding()]
param(
    [string]$Solution = (Join-Path $PSScriptRoot "..\plc\CellCtl.sln"),
    [string]$OutDir = (Join-Path $PSScriptRoot "..\out\boot"),
    [string]$ProgId = "TcXaeShell.DTE.15.0",     # TwinCAT 3.1.4024 XAE shell; VS: VisualStudio.DTE.15.0
    [string]$PlcName = "CellPlc",
    [string]$TestTask = "TestTask",
    [switch]$WithTests
)
$ErrorActionPreference = "Stop"
Set-StrictMode -Version Latest

# One line on stderr and exit status 1 (finally blocks still close XAE).
function Fail([string]$Message) { [Console]::Error.WriteLine("build_boot: $Message"); exit 1 }

# 1. The version, parsed as cellctl/bootproject.py parses it.
$plcDir = Split-Path -Parent (Resolve-Path $Solution)
$gvl = @(Get-ChildItem -Path $plcDir -Recurse -Filter "GVL_Ads.TcGVL")
if ($gvl.Count -ne 1) { Fail "expected one GVL_Ads.TcGVL under $plcDir, found $($gvl.Count)" }
$decl = [regex]::Matches((Get-Content -Raw $gvl[0].FullName),
    '(?m)^\s*sVersion\s*:\s*STRING(?:\s*[\(\[]\s*\d+\s*[\)\]])?\s*:=\s*''([^''$]*)''\s*;')
if ($decl.Count -ne 1 -or -not $decl[0].Groups[1].Value.Trim()) {
    Fail "$($gvl[0].FullName): expected one declaration like  sVersion : STRING(31) := '1.2.3';"
}
$version = $decl[0].Groups[1].Value.Trim()

# COM calls into a busy XAE are rejected now and then (RPC_E_CALL_REJECTED): retry them.
Add-Type -TypeDefinition @"
using System; using System.Runtime.InteropServices;
[ComImport, Guid("00000016-0000-0000-C000-000000000046"), InterfaceType(ComInterfaceType.InterfaceIsIUnknown)]
interface IOleMessageFilter {
    [PreserveSig] int HandleInComingCall(int t, IntPtr h, int ms, IntPtr i);
    [PreserveSig] int RetryRejectedCall(IntPtr h, int ms, int rejectType);
    [PreserveSig] int MessagePending(IntPtr h, int ms, int pendingType);
}
public class RetryFilter : IOleMessageFilter {
    [DllImport("Ole32.dll")] static extern int CoRegisterMessageFilter(IOleMessageFilter f, out IOleMessageFilter old);
    public static void Register() { IOleMessageFilter old; CoRegisterMessageFilter(new RetryFilter(), out old); }
    public static void Revoke() { IOleMessageFilter old; CoRegisterMessageFilter(null, out old); }
    int IOleMessageFilter.HandleInComingCall(int t, IntPtr h, int ms, IntPtr i) { return 0; }
    int IOleMessageFilter.RetryRejectedCall(IntPtr h, int ms, int rejectType) { return rejectType == 2 ? 99 : -1; }
    int IOleMessageFilter.MessagePending(IntPtr h, int ms, int pendingType) { return 2; }
}
"@
[RetryFilter]::Register()
$dte = $null
try {
    # 2. A hidden XAE shell with the solution.
    $dte = New-Object -ComObject $ProgId
    $dte.SuppressUI = $true
    $dte.MainWindow.Visible = $false
    $dte.Solution.Open((Resolve-Path $Solution).Path)
    $sysManager = $dte.Solution.Projects.Item(1).Object   # ITcSysManager of CellCtl.tsproj

    # 3. The test configuration: a test task runs PRG_Tests only when asked for.
    $task = $null
    try { $task = $sysManager.LookupTreeItem("TIRT^$TestTask") } catch { }   # throws when absent
    if ($task) {
        $task.Disabled = $(if ($WithTests) { 0 } else { 1 })   # DISABLED_STATE: 0 on, 1 off
    } elseif ($WithTests) {
        Fail "-WithTests: the system has no task $TestTask calling PRG_Tests"
    }

    # 4. Build; the error list holds the compiler's messages with file and line.
    $dte.Solution.SolutionBuild.Build($true)
    $errors = @()
    $items = $dte.ToolWindows.ErrorList.ErrorItems
    for ($i = 1; $i -le $items.Count; $i++) {
        $e = $items.Item($i)
        # EnvDTE80.vsBuildErrorLevel: Low 1, Medium 2 (warnings), High 4 (errors); some COM
        # bridges hand back the member's name instead of its value
        if ("$($e.ErrorLevel)" -in @("4", "vsBuildErrorLevelHigh")) {
            $errors += "$($e.FileName)($($e.Line)): $($e.Description)"
        }
    }
    if ($errors.Count -gt 0 -or $dte.Solution.SolutionBuild.LastBuildInfo -ne 0) {
        $errors | ForEach-Object { Write-Host $_ }
        Fail "the build failed with $($errors.Count) error(s); nothing was exported"
    }

    # 5. The PLC boot project (autostart), then a copy of the boot folder.
    $plc = $sysManager.LookupTreeItem("TIPC^$PlcName")      # ITcPlcProject
    $plc.BootProjectAutostart = $true
    $plc.GenerateBootProject($true)
    $bootSrc = Join-Path $env:TWINCAT3DIR "Boot"
    if (-not (Test-Path $bootSrc)) { Fail "no boot folder at $bootSrc after GenerateBootProject" }
    if (Test-Path $OutDir) { Remove-Item -Recurse -Force $OutDir }
    New-Item -ItemType Directory -Force $OutDir | Out-Null
    Copy-Item -Recurse -Path (Join-Path $bootSrc "*") -Destination $OutDir
} finally {
    if ($dte) { $dte.Solution.Close($false); $dte.Quit() }
    [RetryFilter]::Revoke()
}

# 6. The manifest (the same format and rules as cellctl/bootproject.py).
$root = (Resolve-Path $OutDir).Path.TrimEnd('\') + '\'
$files = Get-ChildItem -Path $OutDir -Recurse -File | Where-Object { $_.Name -ne "cellctl-boot.json" } |
    ForEach-Object {
        [ordered]@{
            path   = $_.FullName.Substring($root.Length).Replace('\', '/')
            size   = $_.Length
            sha256 = (Get-FileHash -Algorithm SHA256 $_.FullName).Hash.ToLowerInvariant()
        }
    }
$files = @($files | Sort-Object { $_.path })   # for people reading it: the order is not significant
if ($files.Count -eq 0) { Fail "the exported boot folder $OutDir is empty" }
$manifest = [ordered]@{
    format          = "cellctl-boot/1"
    project         = $PlcName
    project_version = $version
    created_utc     = (Get-Date).ToUniversalTime().ToString("yyyy-MM-ddTHH:mm:ssZ")
    tool            = "build_boot.ps1"
    files           = $files
}
$json = ConvertTo-Json -InputObject $manifest -Depth 4
[IO.File]::WriteAllText((Join-Path $OutDir "cellctl-boot.json"), $json, (New-Object Text.UTF8Encoding $false))
Write-Host "boot project $version with $($files.Count) files in $OutDir"
