// ws2, a workspace (station ws2): a table with a fixture (fix2) whose clamp its PLC drives.
workspace(ws2).
fixture(fix2).

+!clamp <- command(clamp, close); .print("fix2 clamped").
+!unclamp <- command(clamp, open); .print("fix2 open").
+partInFixture[source(percept)] <- .print("a part is in fix2").
-partInFixture[source(percept)] <- .print("fix2 is empty").
