// .wait runs on simulated time in `geobdi agents run`: the order is exact
!a.
!b.
!w.
+!a <- .wait(30); .print("a after 30").
+!b <- .wait(10); .print("b after 10"); +ready(b).
+!w <- .wait({+ready(Who)}); .print("w saw ready from ", Who); .wait({+never}, 50); .print("not printed").
-!w[error(E)] <- .print("w: ", E).
