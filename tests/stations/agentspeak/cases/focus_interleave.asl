// an intention waits for its belief events (with or without a plan for them) while the other
// intentions go round-robin; !! starts intentions that interleave. Expected output: Jason 3.3.2's
!a.
!b.
+!a <- +x1; +x2; +x3; .print(a1); !!c; .print(a2); .print(a3).
+!b <- .print(b1); .print(b2); +y; .print(b3); .print(b4); .print(b5).
+!c <- .print(c1); -x1; .print(c2); .print(c3).
+x2 <- .print(x2); +z; .print(x2_end).
+y <- .print(y1); .print(y2).
-x1 <- .print(minus_x1).
