// a handler run on the intention of the belief change fails: the calling goal's -!g plan
// handles it, as for a subgoal. Expected output: Jason 3.3.2's
!g.
+!g <- .print(g1); +b; .print(never).
+b <- .print(in_b); .fail.
-!g[error(E)] <- .print(recovered, E).
