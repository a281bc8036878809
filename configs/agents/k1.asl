// k1, a KUKA KR 6 R900 sixx arm (station k1). Its PLC drives the tool changer (toolLock), the gripper
// (gripperClose) and the drives (drivesEnabled); its inputs arrive as percepts (toolLocked, gripperClosed,
// partInGripper, ..., plcTripped). !e_canMov, !e_canMovGr, !e_canPlace are the §4 encapsulation.
arm(k1).
tool(gr5).                                  // locked on the flange at start (configs/cell.toml)

// moving: the geometric goal first (§4, last paragraph), then what it means for us
+!moveTo(X) <- !e_canMov(k1, curr, X); .print("at ", X).

// the PLC's devices: each action waits for the device to report done (or fails saying why)
+!grip <- command(gripper, close).
+!release <- command(gripper, open).
+!lockTool(G) <- command(toolChanger, lock); -+tool(G); .print("locked ", G).
+!unlockTool <- command(toolChanger, unlock); ?tool(G); -tool(G); .print("unlocked ", G).

// the watchdog drove the outputs safe while we did not answer: say so; !resume clears it
+plcTripped[source(percept)] <- .print("my PLC tripped: drives disabled, tool and gripper held").
+!resume <- resetPlc; setOutput(drivesEnabled, true); .print("PLC reset, drives enabled").
