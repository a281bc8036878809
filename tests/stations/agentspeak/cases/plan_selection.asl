// relevant plans are tried in source order; the first applicable one is chosen; events are FIFO
!start.
+!start <- !p(1); !p(5); +e(1); +e(2); +e(3).
+!p(X) : X > 3 <- .print("first applicable for ", X).
+!p(X) <- .print("fallback for ", X).
+!p(X) : true <- .print("never: a later plan").
+e(X) <- .print("event e(", X, ")").
