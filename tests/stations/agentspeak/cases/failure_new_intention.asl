// a failure under !! fails only the new intention
!start.
+!start <- !!worker; .print("main 1"); .print("main 2"); .print("main 3").
+!worker <- .print("worker"); ?nothing(_).
-!worker[error(E)] <- .print("worker failed: ", E).
