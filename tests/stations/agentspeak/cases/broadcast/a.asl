!start.
+!start <- .broadcast(tell, hello); .send([c, b], tell, bye).
