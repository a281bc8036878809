// the handler is found below frames without one; error annotations carry the failing formula
!start.
+!start <- !l1; .print("after l1").
+!l1 <- !l2; .print("not printed 1").
+!l2 <- !l3; .print("not printed 2").
+!l3 <- X = 1; X > 2.
-!l1[error(E), code(C)] <- .print("l1 failed: ", E, " in ", C).
