// an atomic intention keeps the turn through the belief events it raises.
// Expected output: Jason 3.3.2's
!b.
!a.
@[atomic] +!a <- .print(a1); +x; .print(a2); +nox; .print(a3).
+!b <- .print(b1); .print(b2); .print(b3); .print(b4).
+x <- .print(x1); .print(x2).
