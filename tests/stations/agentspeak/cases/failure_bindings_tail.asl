// a failure plan's bindings reach the caller through tail calls and through a belief handler.
// Expected output: Jason 3.3.2's
!t.
!u.
+!t <- !count(0, R); .print(R).
+!count(N, R) : N < 3 <- .print(n, N); !count(N+1, R).
+!count(N, R) <- .fail.
-!count(N, R) <- R = failed_at(N).
+!u <- !h(Y); .print(u, Y).
+!h(Y) <- +trigger; .print(never).
+trigger <- .fail.
-!h(Y)[error(E)] <- Y = E.
