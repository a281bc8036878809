// a failing +?g plan raises -?g, as a failing +!g plan raises -!g
!start.
+!start <- ?fragile(X); .print("after ?fragile").
+?fragile(X) <- ?nothing(X).
-?fragile(X)[error(E)] <- .print("-?fragile handled: ", E).
