// ws1, a workspace (station ws1): a table with a fixture (fix1) whose clamp its PLC drives, and the
// transfer line's stop at ws1 (palletCall, gateRelease, palletPresent) with the pallet fixture's clamp.
workspace(ws1).
fixture(fix1).

+!clamp <- command(clamp, close); .print("fix1 clamped").
+!unclamp <- command(clamp, open); .print("fix1 open").
+partInFixture[source(percept)] <- .print("a part is in fix1").
-partInFixture[source(percept)] <- .print("fix1 is empty").

// the pallet carrier: call it here and clamp it; unclamp it and let it go
+!getPallet <- command(stop, call); command(palletClamp, close); .print("pallet clamped at ws1").
+!sendPallet <- command(palletClamp, open); command(stop, release); .print("pallet released from ws1").
