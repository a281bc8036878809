!start.
+!start <- .send(bob, tell, heard(1)).
+!hi[source(S)] <- .print("hi from ", S).
