// k1, a KUKA KR 6 R900 sixx arm (station k1). Its PLC drives the tool changer (toolLock; command
// lock(T) / unlock: the geometry server couples or lets go of the tool), the gripper (gripperClose;
// close / open: the part it is at is gripped, or set down where the arm is) and the drives
// (drivesEnabled). Its inputs arrive as percepts: toolLocked, toolId(T), overSlot, gripperClosed,
// partInGripper, heldPart(P), overFixture, ..., plcTripped. !e_canMov, !e_canMovGr, !e_canPlace are
// the §4 encapsulation.
arm(k1).
tool(gr5).                                  // locked on the flange at start (configs/cell.toml)

// moving: the geometric goal first (§4, last paragraph), then what it means for us
+!moveTo(X) <- !e_canMov(k1, curr, X); .print("at ", X).

// the PLC's devices: each action waits for the device to report done (or fails saying why)
+!grip <- command(gripper, close).
+!release <- command(gripper, open).
+!lockTool(G) <- command(toolChanger, lock(G)); -+tool(G); .print("locked ", G).
+!unlockTool <- command(toolChanger, unlock); ?tool(G); -tool(G); .print("unlocked ", G).

// fetch a gripper of a kind from the rack (the fetch-tool scenario): ask the rack for a free one and
// for a free slot, put our own tool back into that slot, take the new one, go home, and say so
+!fetchTool(Kind)
    <- .send(rack, askOne, freeGripper(Kind, _), freeGripper(Kind, New));
       .send(rack, askOne, freeSlot(_), freeSlot(Slot));
       .print("fetching ", New, " (", Kind, "); my tool goes to ", Slot);
       !returnTool(Slot);
       !takeTool(New);
       !e_canMov(k1, curr, home);
       .broadcast(tell, hasTool(k1, New));
       .print("fetched ", New, ", back home").
-!fetchTool(Kind)[error_msg(M)] <- .print("cannot fetch a ", Kind, " gripper: ", M); .fail.

+!returnTool(Slot) : tool(T)
    <- !e_canMov(k1, curr, Slot); command(toolChanger, unlock); -tool(T); .print("returned ", T, " to ", Slot).
+!returnTool(_).
+!takeTool(T) <- !e_canMov(k1, curr, T); command(toolChanger, lock(T)); +tool(T); .print("locked ", T).

// the watchdog drove the outputs safe while we did not answer: say so; !resume clears it
+plcTripped[source(percept)] <- .print("my PLC tripped: drives disabled, tool and gripper held").
+!resume <- resetPlc; setOutput(drivesEnabled, true); .print("PLC reset, drives enabled").
