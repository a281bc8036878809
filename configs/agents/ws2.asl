// ws2, a workspace (station ws2): a table with a fixture (fix2) whose clamp its PLC drives, and the
// transfer line's stop at ws2 (palletCall, gateRelease, palletPresent) with the pallet fixture's clamp.
workspace(ws2).
fixture(fix2).

+!clamp <- command(clamp, close); .print("fix2 clamped").
+!unclamp <- command(clamp, open); .print("fix2 open").
+partInFixture[source(percept)] <- .print("a part is in fix2").
-partInFixture[source(percept)] <- .print("fix2 is empty").

// the pallet carrier: call it here and clamp it; unclamp it and let it go
+!getPallet <- command(stop, call); command(palletClamp, close); .print("pallet clamped at ws2").
+!sendPallet <- command(palletClamp, open); command(stop, release); .print("pallet released from ws2").
