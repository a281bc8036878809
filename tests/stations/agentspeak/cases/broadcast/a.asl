!start.
+!start <- .broadcast(tell, hello).
