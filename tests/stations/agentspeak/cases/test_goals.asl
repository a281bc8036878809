v(1).
!start.
+!start <- ?v(X); .print("v ", X); ?w(Y); .print("w ", Y); ?z(_).
+?w(Y) <- Y = 42.
-!start[error(E), code_line(L)] <- .print("start failed: ", E, " at line ", L).
