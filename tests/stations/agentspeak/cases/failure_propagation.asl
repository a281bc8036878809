// as Jason's Intention.findEventForFailure: a failure inside a -!g plan stops the search at the
// -!g frame (it is not a goal addition), so -!start does not run and the intention is dropped
!start.
+!start <- !g; .print("not printed").
+!g <- .print("in g"); .fail.
-!g <- .print("handling g"); .fail(error(still_failing)).
-!start[error(E)] <- .print("not printed either: ", E).
