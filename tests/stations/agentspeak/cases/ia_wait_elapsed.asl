// .wait({+e}, T, E): succeeds on the event or at the timeout, E the milliseconds waited;
// .wait({+e}, T) fails at the timeout. Expected output: Jason 3.3.2's
!waiter.
!poke.
+!waiter <-
    .wait({+go(X)}, 2000, E1); .print(got, X); if (E1 >= 200 & E1 < 2000) { .print(in_time) };
    .wait({+never}, 300, E2); .print(timeout_ok); if (E2 >= 300) { .print(waited_enough) };
    .wait({+never2}, 300); .print(not_here).
-!waiter[error(E)] <- .print(failed, E).
+!poke <- .wait(200); +go(7).
