// a -!g plan that fails passes the failure to the goal that called g (Jason 3); the paper's
// "the goal still fails after -!e_p" is written this way
!start.
+!start <- !g; .print("not printed").
+!g <- .print("in g"); .fail.
-!g <- .print("handling g"); .fail(error(still_failing)).
-!start[error(E)] <- .print("start failed too: ", E).
