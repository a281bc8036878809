// ws1, a workspace (station ws1): a table with a fixture (fix1) whose clamp its PLC drives.
workspace(ws1).
fixture(fix1).

+!clamp <- command(clamp, close); .print("fix1 clamped").
+!unclamp <- command(clamp, open); .print("fix1 open").
+partInFixture[source(percept)] <- .print("a part is in fix1").
-partInFixture[source(percept)] <- .print("fix1 is empty").
