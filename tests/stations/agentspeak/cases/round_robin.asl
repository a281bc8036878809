// one formula per intention per cycle, intentions in turn
!a.
!b.
+!a <- .print(a1); .print(a2); .print(a3).
+!b <- .print(b1); .print(b2); .print(b3).
