// .wait({+b}) wakes when another intention's body adds b (with and without a plan for +b).
// Expected output: Jason 3.3.2's
!w.
!a.
!v.
+!w <- .wait({+b}); .print(w1); .print(w2); .print(w3).
+!v <- .wait({+c(X)}); .print(v1, X); .print(v2).
+!a <- .print(a1); +b; .print(a2); +c(5); .print(a3); .print(a4).
+c(X) <- .print(c_handler, X).
